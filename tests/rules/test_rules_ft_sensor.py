"""mic_node's intake of wrist F/T sensors in their own frames, without DDS: the inputs of
mic_controller.rules on dual_arm_box's controller with ``arms.left.ft_sensor`` set, fed
message-like objects. The left wrench is held mapped to the paper's convention at the q of
its tick's joint sample; a frame_id the node does not expect is refused once per cause,
naming it; the right arm (no sensor) keeps the world-frame contract."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from helpers.rules_rig import MS, Clock, Log, Outputs
from mic_controller import topics
from mic_controller.core.ft_sensor import sensor_reading
from mic_controller.factory import wrist_sensors
from mic_controller.rules.inputs import Inputs
from mic_controller.rules.node_config import SPEC, configure, scenario_defaults
from mic_controller.rules.tick_cycle import TickCycle
from mic_controller.scenario import load_scenario

FT = (
    "arms.left.ft_sensor={name: left_ft, position: [0.01, -0.02, -0.06], rpy: [0.3, -0.2, 0.5],"
    " tool: {mass: 0.8, com: [0.005, 0.01, 0.03]}, bias: {force: [1.5, -0.7, 2.0]}}"
)
LEFT, RIGHT = topics.ft_wrench("left"), topics.ft_wrench("right")


def stamp(tick: int) -> SimpleNamespace:
    return SimpleNamespace(sec=0, nanosec=tick * MS)


def wrench_msg(tick: int, frame: str, w: np.ndarray) -> Any:
    v = [float(x) for x in w]
    return SimpleNamespace(
        header=SimpleNamespace(stamp=stamp(tick), frame_id=frame),
        wrench=SimpleNamespace(
            force=SimpleNamespace(x=v[0], y=v[1], z=v[2]),
            torque=SimpleNamespace(x=v[3], y=v[4], z=v[5]),
        ),
    )


def joints_msg(tick: int, names: list[str], q: np.ndarray) -> Any:
    return SimpleNamespace(
        header=SimpleNamespace(stamp=stamp(tick)),
        name=names,
        position=list(q),
        velocity=[0.0] * len(q),
    )


class Rig:
    def __init__(self) -> None:
        s = load_scenario("dual_arm_box", [FT])
        defaults = SPEC.defaults({**scenario_defaults(s), "scenario": "dual_arm_box"})
        config, controller, trajectory = configure(s, SPEC.check(defaults))
        self.log = Log()
        self.cycle = TickCycle(config.cycle, controller, trajectory, Outputs(), self.log, Clock())
        self.names = [f"{a.name}_{j}" for a in s.arms for j in a.joints]
        self.sensors = wrist_sensors(s, controller)
        self.inputs = Inputs(self.cycle, self.names, lambda data: None, self.sensors)
        self.gravity = s.physics.gravity
        self.q = np.concatenate([a.initial_q for a in s.arms])
        self.bias = s.arms[0].ft_sensor.bias if s.arms[0].ft_sensor else np.zeros(6)

    def reading(self, q_left: np.ndarray, w: np.ndarray) -> np.ndarray:
        """What the left sensor reads at ``q_left`` with ``w`` on the object at the grasp."""
        sensor = self.sensors["left"]
        arm = sensor.arm
        (o, R, _), (e, _, _) = arm.frame_states(
            [sensor.frame, arm.ee_frame_name], q_left, 0 * q_left
        )
        return sensor_reading(R, o, e, w, sensor.tool, self.gravity) + self.bias

    def held(self, topic: str) -> np.ndarray:
        return np.asarray(self.cycle.samples[topic].value)


def test_a_sensor_frame_reading_is_held_as_the_wrench_on_the_object_at_its_ticks_q() -> None:
    rig = Rig()
    on_left, _, _ = rig.inputs.wrench[LEFT]
    on_right, _, _ = rig.inputs.wrench[RIGHT]
    w = np.array([3.0, -25.0, 2.0, 0.3, -0.1, 0.2])
    q1 = rig.q.copy()
    assert rig.inputs.joints_message(joints_msg(1, rig.names, q1))
    assert on_left(wrench_msg(1, "left_ft", rig.reading(q1[:7], w)))  # after its joints
    assert on_right(wrench_msg(1, "world", w))
    np.testing.assert_allclose(rig.held(LEFT), w, atol=1e-9)
    np.testing.assert_array_equal(rig.held(RIGHT), w)  # the world-frame contract, as is
    # Tick 2: the wrench before its joint sample (as in /sim/sensors), the arm moved: held at
    # tick 1's q first, then mapped again at tick 2's before that sample is stored.
    q2 = q1.copy()
    q2[:7] += 0.05
    assert on_left(wrench_msg(2, "left_ft", rig.reading(q2[:7], w)))
    assert not np.allclose(rig.held(LEFT), w, atol=1e-3)
    assert rig.inputs.joints_message(joints_msg(2, rig.names, q2))
    np.testing.assert_allclose(rig.held(LEFT), w, atol=1e-9)
    assert rig.cycle.counters.refused == {}


def test_a_frame_the_node_does_not_know_is_refused_once_per_cause_naming_it() -> None:
    rig = Rig()
    on_left, _, _ = rig.inputs.wrench[LEFT]
    on_right, _, _ = rig.inputs.wrench[RIGHT]
    assert rig.inputs.joints_message(joints_msg(1, rig.names, rig.q))
    for tick in (1, 2):
        assert not on_left(wrench_msg(tick, "world", np.zeros(6)))
        assert not on_left(wrench_msg(tick, "tool0", np.zeros(6)))
        assert not on_right(wrench_msg(tick, "right_ft", np.zeros(6)))
    assert rig.cycle.counters.refused == {LEFT: 4, RIGHT: 2}
    left_world = (
        f"{LEFT}: sample refused: frame_id 'world' is not the frame of this arm's wrist "
        "sensor: expected 'left_ft'"
    )
    assert rig.log.count(left_world, "warning") == 1
    assert rig.log.count(f"{LEFT}: sample refused: frame_id 'tool0'", "warning") == 1
    right = f"{RIGHT}: sample refused: frame_id 'right_ft' is not a frame mic_node knows"
    assert rig.log.count(right, "warning") == 1
    assert len(rig.log.lines) == 3
