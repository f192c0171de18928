"""The envelope of the law's efforts (mic_controller.rules.envelope): the law commands only
once every end-effector is on its grasp, ramps in and out, holds after a stop, and leaves the
gravity of a robot that compensates its own out of what it sends."""

from __future__ import annotations

import numpy as np
import pytest

from helpers.rules_rig import Rig, make_rig
from mic_controller.rules.envelope import HOLDING, RUNNING, WAITING, Envelope, EnvelopeConfig
from mic_controller.rules.safe_step import STATUS_HOLD


def with_envelope(rig: Rig, **settings: object) -> Rig:
    config = EnvelopeConfig(**settings)  # type: ignore[arg-type]
    cycle = rig.cycle
    cycle.envelope = Envelope(config, cycle.law.controller, cycle.law, rig.log)
    return rig


def efforts(rig: Rig, tick: int) -> list[np.ndarray]:
    stamp, result = rig.out.ticks[-1]
    assert stamp == tick * 1_000_000
    return result.efforts


def test_with_the_defaults_the_law_passes_unchanged_from_the_first_tick() -> None:
    rig = make_rig("dual_arm_box")
    rig.feed(1)
    ((_, result),) = rig.out.ticks
    assert rig.cycle.envelope.phase == RUNNING and not result.status & STATUS_HOLD
    assert result.output is not None and result.efforts is result.output.efforts


def test_an_arm_off_its_grasp_holds_gravity_until_it_is_on_it() -> None:
    rig = make_rig("dual_arm_box")
    on_grasp = rig.q.copy()
    rig.q[1] += 0.1  # the left arm's shoulder: its end-effector some cm off the grasp
    for tick in (1, 2, 3):
        rig.feed(tick)
        _, result = rig.out.ticks[-1]
        assert result.status & STATUS_HOLD
        q = [rig.q[:7], rig.q[7:]]
        for got, want in zip(result.efforts, rig.cycle.law.gravity(q), strict=True):
            np.testing.assert_array_equal(got, want)
    assert rig.log.count("arm left: its end-effector is", "warning") == 1
    assert rig.log.count("arm right") == 0
    rig.q = on_grasp
    rig.feed(4)
    _, result = rig.out.ticks[-1]
    assert rig.cycle.envelope.phase == RUNNING and not result.status & STATUS_HOLD
    assert rig.log.count("every end-effector is on its grasp", "info") == 1


def test_efforts_ramp_in_from_gravity_compensation_to_the_law() -> None:
    ramped = with_envelope(make_rig("dual_arm_box"), ramp_in_s=0.01)
    direct = make_rig("dual_arm_box")
    q = [direct.q[:7], direct.q[7:]]
    gravity = direct.cycle.law.gravity(q)
    for tick in range(1, 15):
        ramped.feed(tick)
        direct.feed(tick)
        share = min(1.0, (tick - 1) / 10)
        for got, law, g in zip(efforts(ramped, tick), efforts(direct, tick), gravity, strict=True):
            np.testing.assert_allclose(got, g + share * (law - g), rtol=0, atol=1e-9)
        assert bool(ramped.out.ticks[-1][1].status & STATUS_HOLD) == (share < 1.0)


def test_a_stop_ramps_out_to_a_gravity_hold_and_resume_waits_for_the_grasps() -> None:
    rig = with_envelope(make_rig("dual_arm_box"), ramp_out_s=0.005)
    q = [rig.q[:7], rig.q[7:]]
    gravity = rig.cycle.law.gravity(q)
    rig.feed(1)
    rig.cycle.envelope.stop()
    assert rig.log.count("stopping: ramping out", "info") == 1
    shares = []
    for tick in range(2, 10):
        rig.feed(tick)
        law = rig.out.ticks[-1][1].output
        assert law is not None
        got = efforts(rig, tick)[0]
        shares.append(
            float(np.linalg.norm(got - gravity[0]) / np.linalg.norm(law.efforts[0] - gravity[0]))
        )
    np.testing.assert_allclose(shares, [1.0, 0.8, 0.6, 0.4, 0.2, 0.0, 0.0, 0.0], atol=1e-9)
    assert rig.cycle.envelope.held and rig.cycle.envelope.phase == HOLDING
    rig.cycle.envelope.resume()
    assert rig.cycle.envelope.phase == WAITING
    rig.feed(10)
    assert rig.cycle.envelope.phase == RUNNING


def test_an_arm_whose_robot_compensates_gravity_gets_the_law_less_its_gravity() -> None:
    own = with_envelope(make_rig("dual_arm_box"), compensates_gravity=(True, False))
    plain = make_rig("dual_arm_box")
    own.feed(1)
    plain.feed(1)
    arm = own.cycle.law.controller.arms[0]
    g_left = arm.gravity_torque(own.q[:7])
    left, right = efforts(own, 1)
    np.testing.assert_allclose(left, efforts(plain, 1)[0] - g_left, atol=1e-12)
    np.testing.assert_array_equal(right, efforts(plain, 1)[1])
    assert np.linalg.norm(g_left) > 10.0  # a real difference: the iiwa's shoulder holds ~28 N m


def test_a_robot_that_compensates_gravity_gets_zero_while_held() -> None:
    rig = with_envelope(make_rig("dual_arm_box"), compensates_gravity=(True, True))
    rig.q[1] += 0.1  # off the grasp: the hold
    rig.feed(1)
    for e in efforts(rig, 1):
        np.testing.assert_allclose(e, 0.0, atol=1e-9)


@pytest.mark.parametrize("name", ["grasp_tolerance_m", "ramp_in_s", "ramp_out_s"])
def test_the_envelope_settings_come_from_the_node_parameters(name: str) -> None:
    rig = make_rig("dual_arm_box", **{name: 0.5})
    assert getattr(rig.cycle.envelope.config, name) == 0.5
