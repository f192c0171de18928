"""The safe step: the law's call, gravity compensation as the safe output, never a
non-finite effort, the tick's status bits (mic_msgs/MicState's)."""

from __future__ import annotations

import numpy as np
import pytest

from helpers.rules_rig import Log, make_rig
from mic_controller.core.laws import NonFiniteEffortError
from mic_controller.rules import safe_step
from mic_controller.rules.safe_step import SafeStep


def law(error: Exception | None = None, efforts: list[np.ndarray] | None = None) -> SafeStep:
    rig = make_rig("dual_arm_box")
    step = SafeStep(rig.cycle.law.controller, Log())
    if error is not None:

        def fail(_inputs: object) -> None:
            raise error

        step.controller.step = fail  # type: ignore[method-assign,assignment]
    return step


def arms_q() -> list[np.ndarray]:
    rig = make_rig("dual_arm_box")
    return [rig.q[:7], rig.q[7:]]


@pytest.mark.parametrize(
    ("error", "status"),
    [
        (
            NonFiniteEffortError("effort of arm left is not finite"),
            safe_step.STATUS_NONFINITE_OUTPUT,
        ),
        (ValueError("object twist has the wrong shape"), safe_step.STATUS_INPUT_REJECTED),
        (RuntimeError("anything else"), safe_step.STATUS_INPUT_REJECTED),
    ],
)
def test_a_law_that_fails_gives_gravity_compensation_and_says_why(
    error: Exception, status: int
) -> None:
    step = law(error)
    q = arms_q()
    result = step.step(lambda: None, q, stale=False, stamp_ns=1_000_000)  # type: ignore[arg-type,return-value]
    assert result.output is None and result.status == status
    for got, want in zip(result.efforts, step.gravity(q), strict=True):
        np.testing.assert_array_equal(got, want)
    assert isinstance(step.log, Log) and len(step.log.lines) == 1


def test_after_a_tick_without_the_law_the_law_starts_afresh() -> None:
    step = law()
    resets: list[bool] = []
    step.controller.reset = lambda: resets.append(True)  # type: ignore[method-assign]
    q = arms_q()
    step.step(lambda: None, q, stale=True, stamp_ns=0)  # type: ignore[arg-type,return-value]
    assert resets == []
    step.step(lambda: None, q, stale=False, stamp_ns=1)  # type: ignore[arg-type,return-value]
    assert resets == [True]


def test_an_arm_model_that_refuses_q_gets_zero_effort() -> None:
    step = law()
    q = arms_q()
    q[0][1] = np.nan
    result = step.step(lambda: None, q, stale=True, stamp_ns=0)  # type: ignore[arg-type,return-value]
    assert np.all(result.efforts[0] == 0.0) and np.any(result.efforts[1] != 0.0)


def test_a_non_finite_effort_never_leaves() -> None:
    """The last guard before the wire: whatever made a non-finite effort, zeros go out."""
    step = law()
    arm = step.controller.arms[1]
    arm.gravity_torque = lambda q: np.full(arm.nv, np.nan)  # type: ignore[method-assign]
    result = step.step(lambda: None, arms_q(), stale=True, stamp_ns=0)  # type: ignore[arg-type,return-value]
    assert result.status & safe_step.STATUS_NONFINITE_OUTPUT
    assert all(np.all(e == 0.0) for e in result.efforts)


def test_gravity_compensation_is_clipped_to_the_effort_limits() -> None:
    step = law()
    for arm in step.controller.arms:
        arm.effort_limits = np.full(arm.nv, 0.5)
    for tau in step.gravity(arms_q()):
        assert np.all(np.abs(tau) <= 0.5) and np.any(np.abs(tau) == 0.5)


def test_the_status_bits_are_those_of_mic_state() -> None:
    from mic_msgs.msg import MicState  # noqa: PLC0415 (the message package, no DDS)

    for name in (
        "STATUS_STALE_SENSORS",
        "STATUS_INPUT_REJECTED",
        "STATUS_EFFORT_SATURATED",
        "STATUS_GRASP_REGULARIZED",
        "STATUS_JACOBIAN_DAMPED",
        "STATUS_NONFINITE_OUTPUT",
        "STATUS_HOLD",
    ):
        assert getattr(safe_step, name) == getattr(MicState, name), name
