"""Which estimator configurations mic_node runs (mic_controller.rules.estimator_policy): the
fixed table agrees with the estimator study's figures (docs/estimator_study.json), a refused
configuration stops mic_node's configuration with one line that says why and names the study,
and allow_unbounded_estimator lets it run with a warning (through mic_run's flag too)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from mic_controller.parameters import ParameterError
from mic_controller.rules import estimator_policy
from mic_controller.rules.estimator_policy import Config, decide
from mic_controller.rules.node_config import SPEC, configure, overridden, scenario_defaults
from mic_controller.scenario import ScenarioViews, load_scenario
from mic_sim_bridge import mic_run
from mic_sim_bridge.run_plan import plan_run

REPO = Path(__file__).resolve().parents[2]
STUDY_DATA = REPO / "docs" / "estimator_study.json"
SHIPPED = sorted(p.stem for p in (REPO / "config" / "scenarios").glob("*.yaml"))


def values(scenario_name: str, **changes: Any) -> tuple[Any, dict[str, Any]]:
    scenario = load_scenario(scenario_name)
    return scenario, SPEC.check(SPEC.defaults(scenario_defaults(scenario))) | changes


def study_verdicts() -> dict[Config, bool]:
    """Each configuration the study ran at the middle noise level: bounded at every mass error."""
    verdicts: dict[Config, bool] = {}
    for run in json.loads(STUDY_DATA.read_text())["runs"]:
        case = run["case"]
        if case["noise"] != "middle":
            continue
        key = Config(case["estimator"], case["filter_hz"], case["rate_hz"], case["observer_gain"])
        verdicts[key] = verdicts.get(key, True) and run["bounded"]
    return verdicts


def test_the_table_allows_what_the_study_found_bounded_and_refuses_the_rest() -> None:
    verdicts = study_verdicts()
    assert len(verdicts) >= 30
    wrong = {
        estimator_policy.describe(c): bounded
        for c, bounded in verdicts.items()
        if decide(c).allowed != bounded
    }
    assert wrong == {}
    # Both kinds occur: the study refuses some, allows others.
    assert any(verdicts.values()) and not all(verdicts.values())


def test_the_study_bound_is_issue_26s() -> None:
    data = json.loads(STUDY_DATA.read_text())
    assert data["pp_bound_n"] == 2.0 and data["scenario"] == "dual_arm_box"
    assert data["middle_noise"] == {
        "joint_position_noise": 1e-4,
        "joint_velocity_noise": 1e-3,
        "wrench_force_noise": 0.5,
        "wrench_torque_noise": 0.05,
        "object_position_noise": 1e-4,
        "object_orientation_noise": 1e-4,
        "object_velocity_noise": 1e-3,
    }
    for run in data["runs"]:
        bounded = (
            run["failed"] is None
            and run["saturated"] == 0
            and run["pp_n"] is not None
            and run["pp_n"] <= 2.0
        )
        assert run["bounded"] == bounded, run["label"]


@pytest.mark.parametrize("rate", [50.0, 1000.0, 4000.0])
@pytest.mark.parametrize("filter_hz", [None, 5.0, 20.0, 300.0])
def test_exact_is_always_allowed_the_simulators_truth(filter_hz: float | None, rate: float) -> None:
    decision = decide(Config("exact", filter_hz, rate))
    assert decision.allowed
    assert "simulator's true contact wrench" in decision.reason


def test_the_observer_without_a_filter_at_its_default_gain_is_allowed() -> None:
    assert decide(Config("observer", None, 1000.0, 200.0)).allowed


@pytest.mark.parametrize(
    "config",
    [
        Config("fd2", None, 1000.0),  # the second difference: saturates
        Config("fd1", 20.0, 1000.0),  # a 20 Hz filter rings in the contact
        Config("observer", None, 1000.0, 100.0),  # too slow an observer rings too
        Config("observer", 50.0, 1000.0),  # the filter's lag on the observer's
    ],
    ids=estimator_policy.describe,
)
def test_what_the_study_found_unbounded_is_refused_with_its_figures(config: Config) -> None:
    decision = decide(config)
    assert not decision.allowed
    assert decision.row is not None and " N p-p" in decision.reason


@pytest.mark.parametrize(
    "config",
    [
        Config("fd1", None, 250.0),  # no rate below 500 Hz was studied
        Config("fd1", 10.0, 1000.0),  # nor a cutoff below 20 Hz
        Config("fd1", 50.0, 2000.0),  # nor a filter at another rate than 1 kHz
        Config("observer", None, 2000.0, 300.0),  # nor another gain there
    ],
    ids=estimator_policy.describe,
)
def test_what_the_study_did_not_run_is_refused_as_such(config: Config) -> None:
    decision = decide(config)
    assert not decision.allowed
    if decision.row is None:
        assert decision.reason == "not in the study"


def test_the_refusal_is_one_line_that_says_why_and_names_the_study() -> None:
    config = Config("fd2", None, 1000.0)
    with pytest.raises(ValueError) as error:
        estimator_policy.check(config, allow_unbounded=False)
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith("fd2 without a filter at 1000 Hz is not shown bounded")
    assert "docs/estimator_study.md" in message
    assert decide(config).reason in message
    assert "allow_unbounded_estimator:=true" in message


def test_the_allow_flag_turns_the_refusal_into_a_warning() -> None:
    config = Config("fd2", None, 1000.0)
    warning = estimator_policy.check(config, allow_unbounded=True)
    assert warning is not None and "\n" not in warning
    assert warning.startswith("allow_unbounded_estimator: running estimator fd2 without a filter")
    assert "docs/estimator_study.md" in warning
    assert estimator_policy.check(Config("fd1", None, 1000.0), allow_unbounded=True) is None


def test_mic_nodes_configuration_refuses_an_unbounded_estimator_naming_the_parameter() -> None:
    scenario, given = values("dual_arm_box", estimator="fd2")
    with pytest.raises(ParameterError) as error:
        configure(scenario, given)
    message = str(error.value)
    assert message.startswith("parameter 'estimator': fd2 without a filter at 1000 Hz")
    assert "docs/estimator_study.md" in message and "\n" not in message
    # The filter and the observer's gain are part of the configuration.
    scenario, given = values("dual_arm_box", estimator="fd1", estimator_filter_hz=20.0)
    with pytest.raises(ParameterError, match=r"fd1 with a 20 Hz filter at 1000 Hz"):
        configure(scenario, given)
    scenario, given = values("dual_arm_box", estimator="observer", observer_gain=100.0)
    with pytest.raises(ParameterError, match=r"observer \(K_O 100 1/s\) without a filter"):
        configure(scenario, given)


def test_with_allow_unbounded_estimator_it_runs_and_the_node_logs_why() -> None:
    scenario, given = values("dual_arm_box", estimator="fd2", allow_unbounded_estimator=True)
    config, controller, _ = configure(scenario, given)
    assert controller.estimator.mode == "fd2"
    assert config.estimator_warning is not None
    assert config.estimator_warning.startswith("allow_unbounded_estimator: running estimator fd2")
    assert config.estimator_warning not in overridden(scenario, given)  # a warning of its own
    # An allowed configuration has nothing to warn of, with the flag or without.
    scenario, given = values("dual_arm_box", estimator="fd1", allow_unbounded_estimator=True)
    config, _, _ = configure(scenario, given)
    assert config.estimator_warning is None
    assert all("allow_unbounded" not in line for line in overridden(scenario, given))


def test_the_rate_is_the_one_the_estimator_samples_at() -> None:
    """On its timer, mic_node ticks at control_rate_hz: a slower timer than the sensors is
    the estimator's rate (here 250 Hz, not studied)."""
    scenario, given = values("dual_arm_box", estimator="fd1")
    configure(scenario, given)
    scenario, given = values(
        "dual_arm_box", estimator="fd1", tick_source="timer", control_rate_hz=250.0
    )
    with pytest.raises(ParameterError, match=r"fd1 without a filter at 250 Hz"):
        configure(scenario, given)
    scenario, given = values(
        "dual_arm_box", estimator="fd1", tick_source="timer", control_rate_hz=2000.0
    )
    configure(scenario, given)  # faster than the sensors: still their 1 kHz


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_runs_its_own_estimator_without_the_flag(name: str) -> None:
    scenario, given = values(name)
    config, _, _ = configure(scenario, given)
    assert config.estimator_warning is None


def test_the_demos_scenarios_run_a_robots_estimator_with_noise_and_the_paper_keeps_exact() -> None:
    for name in ("dual_arm_box", "dual_arm_box_stiff"):
        scenario = load_scenario(name, view="world")
        assert scenario.controller.estimator == "observer"
        assert scenario.sensors.wrench_force_noise == 0.5
        assert scenario.sensors.object_velocity_noise == 1e-3
    assert load_scenario("paper_1dof").controller.estimator == "exact"


def test_mic_run_passes_the_flag_to_mic_node_only_when_given() -> None:
    scenario = load_scenario("dual_arm_box")

    def mic_params(*argv: str) -> dict[str, str]:
        options = mic_run.parse_args(["--scenario", "dual_arm_box", "--out", "/runs", *argv])
        views = ScenarioViews(scenario, scenario, ())
        plan = plan_run(options, views, 123, (0, 1), lambda p, n: Path("/opt") / p / n)
        argv_ = plan.child("mic_node").argv
        return dict(a.split(":=", 1) for a in argv_[3::2])

    assert "allow_unbounded_estimator" not in mic_params("--estimator", "fd1")
    flagged = mic_params("--estimator", "fd2", "--allow-unbounded-estimator")
    assert flagged["allow_unbounded_estimator"] == "true" and flagged["estimator"] == "fd2"
