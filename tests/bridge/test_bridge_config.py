"""sim_node's parameter spec and the configuration it makes, without DDS: every parameter
refuses a value of the wrong type and one out of its range, in one line naming it; the
watchdog, executor and tick limit come out of the parameters and the scenario as documented."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mic_controller.parameters import Param, ParameterError
from mic_controller.scenario import load_scenario
from mic_sim_bridge.rules.bridge_config import (
    SPEC,
    command_arms,
    configure,
    executor_kind,
    scenario_name,
    startup_line,
    watchdog,
)

# A value of the wrong type for each kind.
WRONG_TYPE: dict[str, Any] = {
    "string": 7,
    "bool": 1,
    "integer": 2.5,
    "double": "fast",
    "doubles": "fast",
}
# The parameters that take any value of their type: a new parameter must be placed here, or
# be given a range or choices.
UNBOUNDED = {
    "scenario",
    "command_timeout_s",
    "lockstep_timeout_s",
    "start_after_subscriber",
    "start_after_command",
    "separate_after_command",
    "timing_report",
}


def out_of_range(param: Param) -> Any:
    """A value of ``param``'s type it refuses; None when it takes any."""
    if param.choices:
        return "|".join(param.choices) + "_other"
    if param.minimum is not None:
        low = param.minimum - 1
        return int(low) if param.kind == "integer" else float(low)
    if param.maximum is not None:
        high = param.maximum + 1
        return int(high) if param.kind == "integer" else float(high)
    return None


def values(**overrides: Any) -> dict[str, Any]:
    """The spec's defaults with ``overrides``, checked as the node checks them."""
    return SPEC.check(SPEC.defaults({"scenario": "paper_1dof", **overrides}))


def test_no_parameter_is_live_and_every_default_passes_its_own_check() -> None:
    assert SPEC.node == "sim_node"
    assert not [p.name for p in SPEC if p.live]
    for param in SPEC:
        assert param.check(param.default) == param.default, param.name
        assert param.description and "%" not in param.description, param.name


@pytest.mark.parametrize("param", list(SPEC), ids=SPEC.names())
def test_each_parameter_refuses_a_value_of_the_wrong_type_naming_itself(param: Param) -> None:
    with pytest.raises(ParameterError) as refused:
        param.check(WRONG_TYPE[param.kind])
    message = str(refused.value)
    assert message.startswith(f"parameter '{param.name}' must be ")
    assert "\n" not in message


@pytest.mark.parametrize("param", list(SPEC), ids=SPEC.names())
def test_each_parameter_refuses_a_value_out_of_its_range_naming_itself(param: Param) -> None:
    value = out_of_range(param)
    if value is None:
        assert param.name in UNBOUNDED
        return
    assert param.name not in UNBOUNDED
    with pytest.raises(ParameterError) as refused:
        param.check(value)
    assert str(refused.value).startswith(f"parameter '{param.name}' must be ")
    assert repr(value) in str(refused.value)


def test_the_refusals_read_as_before_the_spec() -> None:
    """The messages sim_node printed before its parameters were one spec."""
    cases = {
        ("mode", "fast"): "parameter 'mode' must be lockstep or realtime, got 'fast'",
        ("wait", "spin"): "parameter 'wait' must be sleep or poll, got 'spin'",
        ("clock_period_ticks", 0): "parameter 'clock_period_ticks' must be >= 1, got 0",
        ("status_period_ticks", 0): "parameter 'status_period_ticks' must be >= 1, got 0",
        ("max_ticks", -1): "parameter 'max_ticks' must be >= 0, got -1",
    }
    for (name, value), message in cases.items():
        with pytest.raises(ParameterError, match=f"^{message}$"):
            SPEC[name].check(value)
    # Empty is a choice where it means the scenario's, or the executor that suits ``wait``.
    assert SPEC["watchdog_hold"].check("") == ""
    assert SPEC["executor"].check("") == ""
    assert "(or empty)" in SPEC["executor"].constraints()


def test_timeouts_take_an_integer_as_a_float_and_refuse_what_is_not_finite() -> None:
    assert SPEC["command_timeout_s"].check(1) == 1.0
    assert isinstance(SPEC["command_timeout_s"].check(1), float)
    for bad in (math.nan, math.inf):
        with pytest.raises(ParameterError, match=r"^parameter 'lockstep_timeout_s' must be"):
            SPEC["lockstep_timeout_s"].check(bad)


def test_the_defaults_on_the_paper_plant() -> None:
    scenario = load_scenario("paper_1dof")
    config = configure(scenario, values())
    assert config.mode == "lockstep" and config.lockstep
    assert (config.polling, config.executor) == (False, "events")
    assert (config.status_period, config.clock_period) == (100, 1)
    assert config.period_ns == 1_000_000
    assert config.tick_limit == round(scenario.duration_s * 1000)
    assert config.scenario.watchdog == scenario.watchdog
    assert config.watchdog_timeout_s == scenario.watchdog.lockstep_timeout_s == 2.0
    assert not (config.start_after_subscriber or config.start_after_command)
    assert not (config.separate_after_command or config.timing_report)
    assert startup_line(config) == (
        f"scenario paper_1dof ({scenario.description}); mode lockstep; 1 arm(s); 1000 Hz x "
        f"{scenario.physics.substeps} substeps; watchdog 2 s -> damping hold"
    )


def test_the_watchdog_takes_a_timeout_above_zero_and_a_named_hold() -> None:
    scenario = load_scenario("dual_arm_box").watchdog
    assert watchdog(scenario, values()) == scenario
    assert watchdog(scenario, values(command_timeout_s=0.0, lockstep_timeout_s=-3.0)) == scenario
    changed = watchdog(
        scenario,
        values(command_timeout_s=0.25, lockstep_timeout_s=1.5, watchdog_hold="damping"),
    )
    assert (changed.command_timeout_s, changed.lockstep_timeout_s) == (0.25, 1.5)
    assert (changed.hold, changed.hold_damping) == ("damping", scenario.hold_damping)


def test_each_mode_takes_its_own_watchdog_timeout() -> None:
    scenario = load_scenario("dual_arm_box")
    realtime = configure(scenario, values(mode="realtime", command_timeout_s=0.3))
    assert realtime.watchdog_timeout_s == 0.3
    lockstep = configure(scenario, values(command_timeout_s=0.3, lockstep_timeout_s=0.7))
    assert lockstep.watchdog_timeout_s == 0.7
    assert lockstep.scenario.watchdog.command_timeout_s == 0.3


def test_polling_needs_the_single_threaded_executor() -> None:
    assert executor_kind(values(wait="poll")) == "single"
    assert executor_kind(values(wait="poll", executor="single")) == "single"
    assert executor_kind(values(executor="single")) == "single"
    assert executor_kind(values()) == "events"
    with pytest.raises(ParameterError, match=r"^wait:=poll needs executor:=single \(the events"):
        executor_kind(values(wait="poll", executor="events"))
    scenario = load_scenario("paper_1dof")
    with pytest.raises(ParameterError, match="wait:=poll needs executor:=single"):
        configure(scenario, values(wait="poll", executor="events"))
    assert configure(scenario, values(wait="poll")).polling


def test_the_separate_topics_wait_for_the_command_in_lockstep_only() -> None:
    scenario = load_scenario("paper_1dof")
    assert configure(scenario, values(separate_after_command=True)).separate_after_command
    realtime = configure(scenario, values(separate_after_command=True, mode="realtime"))
    assert not realtime.separate_after_command


def test_max_ticks_overrides_the_scenarios_duration() -> None:
    scenario = load_scenario("paper_1dof")
    assert configure(scenario, values(max_ticks=300)).tick_limit == 300
    assert configure(scenario, values(max_ticks=0)).tick_limit == 10_000


def test_the_scenario_is_required() -> None:
    assert scenario_name(values()) == "paper_1dof"
    with pytest.raises(ParameterError, match=r"^parameter 'scenario' is required \(a name"):
        scenario_name(values(scenario=""))


def test_the_command_limits_are_the_plants_else_the_scenarios_else_none() -> None:
    scenario = load_scenario("dual_arm_box")
    plant_limits = [np.full(7, 10.0 + i) for i in range(2)]
    arms = command_arms(scenario, plant_limits)
    assert [name for name, _, _ in arms] == ["left", "right"]
    assert arms[0][1][0] == "left_lbr_iiwa_joint_1" and len(arms[1][1]) == 7
    assert [limits[0] for _, _, limits in arms] == [10.0, 11.0]
    unlimited = command_arms(scenario, None)
    assert all(np.array_equal(limits, np.zeros(7)) for _, _, limits in unlimited)
    paper = load_scenario("paper_1dof")
    arm = paper.arms[0]
    (only,) = command_arms(paper, None)
    expected = arm.effort_limits if arm.effort_limits is not None else np.zeros(1)
    assert only[1] == ["arm_joint_1"] and np.array_equal(only[2], expected)
