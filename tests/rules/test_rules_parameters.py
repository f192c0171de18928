"""The declarative parameter spec (mic_controller.parameters) and mic_node's: every entry
refuses a value of the wrong type and one out of its range, with one line naming it."""

from __future__ import annotations

from typing import Any

import pytest

from mic_controller.parameters import Param, ParameterError, ParamSpec
from mic_controller.rules.node_config import SPEC, configure, overridden, scenario_defaults
from mic_controller.scenario import load_scenario

WRONG_TYPE: dict[str, Any] = {
    "string": 7,
    "bool": "yes",
    "integer": 1.5,
    "double": "fast",
    "doubles": "fast",
}


def out_of_range(param: Param) -> list[Any]:
    """Values of the right type the spec must refuse."""
    values: list[Any] = []
    if param.choices:
        values.append("no_such_choice")
    low, high = param.minimum, param.maximum
    if param.kind == "integer":
        values += [int(low) - 1] if low is not None else []
        values += [int(high) + 1] if high is not None else []
    if param.kind == "double":
        values += [low - 1.0] if low is not None else []
        values += [high + 1.0] if high is not None else []
        values += [float("nan"), float("inf")]
    if param.kind == "doubles":
        values += [[1.0] * ((param.length or 1) + 1), [float("nan")] * (param.length or 1)]
    return values


@pytest.mark.parametrize("param", SPEC.params, ids=SPEC.names())
def test_every_mic_node_parameter_refuses_a_wrong_type_and_out_of_range_values(
    param: Param,
) -> None:
    default = SPEC.defaults(scenario_defaults(load_scenario("dual_arm_box")))[param.name]
    param.check(default)
    with pytest.raises(ParameterError, match=f"^parameter '{param.name}' must be "):
        param.check(WRONG_TYPE[param.kind])
    for value in out_of_range(param):
        with pytest.raises(ParameterError, match=f"^parameter '{param.name}' must be "):
            param.check(value)


def test_the_refusal_says_what_the_value_must_be() -> None:
    law, rate, gains = SPEC["law"], SPEC["control_rate_hz"], SPEC["object_k_p"]
    with pytest.raises(ParameterError) as error:
        law.check("pid")
    assert str(error.value) == "parameter 'law' must be one of mic, oic, impedance, got 'pid'"
    with pytest.raises(ParameterError) as error:
        SPEC["tick_source"].check("sometimes")
    assert str(error.value) == "parameter 'tick_source' must be sensors or timer, got 'sometimes'"
    with pytest.raises(ParameterError) as error:
        rate.check(0.5)
    assert str(error.value) == "parameter 'control_rate_hz' must be >= 1, got 0.5"
    with pytest.raises(ParameterError) as error:
        gains.check([1.0, 2.0])
    assert str(error.value) == "parameter 'object_k_p' must be 6 finite numbers, got [1.0, 2.0]"
    assert rate.check(500) == 500.0 and isinstance(rate.check(500), float)


def test_choices_with_an_empty_one_and_the_descriptor_words() -> None:
    hold = Param("hold", "string", "", "how to hold", choices=("", "damping", "gravity"))
    with pytest.raises(ParameterError, match=r"must be damping or gravity \(or empty\), got 'x'"):
        hold.check("x")
    assert hold.constraints() == "damping or gravity (or empty); read at start"
    assert SPEC["object_k_p"].constraints() == "6 numbers; live-changeable"
    assert SPEC["control_rate_hz"].constraints() == "within [1, inf]; read at start"


def test_a_spec_lists_each_name_once_and_only_its_own_overrides() -> None:
    one = Param("a", "bool", True, "a")
    with pytest.raises(ValueError, match="listed twice"):
        ParamSpec("n", (one, one))
    with pytest.raises(KeyError):
        SPEC.defaults({"no_such_parameter": 1})
    assert SPEC.part(["law", "scenario"]).names() == ["scenario", "law"]


def test_parameters_that_do_not_fit_the_scenario_are_refused_naming_them() -> None:
    scenario = load_scenario("paper_1dof")
    values = SPEC.defaults({**scenario_defaults(scenario), "sensor_timeout_s": 0.0005})
    with pytest.raises(ParameterError, match="'sensor_timeout_s' must be at least one sensor"):
        configure(scenario, SPEC.check(values))
    values = SPEC.defaults({**scenario_defaults(scenario), "object_k_p": [-5.0] + [1.0] * 5})
    with pytest.raises(ParameterError, match=r"parameters 'object_\*': .*k_p"):
        configure(scenario, SPEC.check(values))


def test_a_parameter_that_differs_from_its_scenario_key_is_said_to_win() -> None:
    scenario = load_scenario("paper_1dof")
    values = SPEC.check(SPEC.defaults(scenario_defaults(scenario)))
    assert overridden(scenario, values) == []
    values |= {"law": "oic", "object_k_p": (400.0, 400.0, 400.0, 1.0, 1.0, 1.0)}
    lines = overridden(scenario, values)
    assert lines[0] == "parameter law = 'oic' overrides the scenario's controller.law = 'mic'"
    assert lines[1].startswith("parameter object_k_p = (400.0, 400.0, 400.0, 1.0, 1.0, 1.0)")
    assert "controller.object_gains.k_p" in lines[1] and len(lines) == 2


def test_the_observer_gain_comes_from_the_scenario_and_the_parameter_wins() -> None:
    scenario = load_scenario("dual_arm_box")
    values = SPEC.check(SPEC.defaults(scenario_defaults(scenario)))
    assert values["observer_gain"] == scenario.controller.observer_gain == 200.0
    values |= {"estimator": "observer", "observer_gain": 150.0}
    _, controller, _ = configure(scenario, values)
    assert controller.estimator.observer_gain == 150.0
    values["observer_gain"] = (
        5000.0  # above the 1 kHz control rate: the discrete observer overshoots
    )
    with pytest.raises(ValueError, match="observer_gain must be at most the sample rate"):
        configure(scenario, values)


def test_object_state_kinematics_is_refused_with_compliant_grasps_saying_why() -> None:
    scenario = load_scenario("dual_arm_box")
    values = SPEC.check(
        SPEC.defaults({**scenario_defaults(scenario), "object_state": "kinematics"})
    )
    with pytest.raises(ParameterError) as error:
        configure(scenario, values)
    assert str(error.value).startswith(
        "parameter 'object_state' kinematics needs rigid grasps: the grasps of left, right "
        "are compliant"
    )
