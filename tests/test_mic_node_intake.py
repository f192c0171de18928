"""mic_node's /sim/sensors intake in one process: the bytes sim_node writes, handed to the
subscription's callback, taken whole (one gather, one finite check) or part by part.

The whole-image path must store exactly what the per-part readers store, and leave every
sample it does not take -- parts of different stamps, a non-finite value, a zero quaternion,
a re-sent tick -- to them, so that each is refused (or taken) as before, naming its topic.
And each tick uses the desired motion at its own stamp, although it is sampled ahead."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from mic_controller import topics
from mic_controller.core.laws import ControlOutput, Diagnostics, ObjectState
from mic_controller.core.spatial import rotation_from_quaternion, rotation_from_vector
from mic_controller.core.trajectory import MinimumJerk
from mic_controller.mic_node import MicNode
from mic_controller.rules.safe_step import StepResult
from mic_controller.scenario import load_scenario
from mic_msgs.msg import MicState
from mic_sim_bridge.plants import ArmMeasurement, Measurement
from mic_sim_bridge.sim_node import SensorImages

pytestmark = pytest.mark.ros

SCENARIO = load_scenario("dual_arm_box")
PERIOD_NS = 1_000_000


class _CountingPublisher:
    """Stands in for the command publisher: counts what would go out."""

    def __init__(self) -> None:
        self.sent = 0

    def publish(self, data: bytes) -> None:
        self.sent += 1


class IntakeNode(MicNode):
    """A mic_node whose tick only notes its stamp (the law is not what is tested here); it
    counts the samples taken whole and the commands re-sent (for a re-sent tick)."""

    def __init__(self, context: Context, estimator: str, whole: bool) -> None:
        super().__init__(
            context=context,
            parameter_overrides=[
                Parameter("scenario", value="dual_arm_box"),
                Parameter("sensor_input", value="sim_sensors"),
                Parameter("estimator", value=estimator),
            ],
        )
        self.ticks: list[int] = []
        self.inputs.take_whole = whole
        self.taken_whole = 0
        self.commands = _CountingPublisher()
        self.pub_cmd = self.commands  # type: ignore[assignment]
        cycle, store_whole = self.cycle, self.cycle.store_whole

        def tick(stamp: int) -> None:
            cycle.gate.last_tick_ns = stamp
            self.ticks.append(stamp)

        def counted(*args: Any) -> None:
            self.taken_whole += 1
            store_whole(*args)

        cycle.tick = tick  # type: ignore[method-assign]
        cycle.store_whole = counted  # type: ignore[method-assign,assignment]


@pytest.fixture(params=["fd1", "exact"])
def nodes(request: pytest.FixtureRequest, rclpy_context: Context) -> Iterator[list[IntakeNode]]:
    """Two mic_nodes: the first takes /sim/sensors whole when it can, the second never."""
    made = [IntakeNode(rclpy_context, request.param, whole) for whole in (True, False)]
    yield made
    for node in made:
        node.destroy_node()


def callback(node: MicNode) -> Any:
    (subscription,) = [s for s in node.subscriptions if s.topic_name == topics.SIM_SENSORS]
    return subscription.callback


def measurement(rng: np.random.Generator) -> Measurement:
    arms = [
        ArmMeasurement(
            rng.normal(0.0, 1.0, len(a.joints)),
            rng.normal(0.0, 1.0, len(a.joints)),
            rng.normal(0.0, 10.0, len(a.joints)),
            rng.normal(0.0, 20.0, 6),
        )
        for a in SCENARIO.arms
    ]
    return Measurement(
        arms,
        rng.normal(0.0, 1.0, 3),
        rotation_from_vector(rng.normal(0.0, 1.0, 3)),
        rng.normal(0.0, 1.0, 6),
        rng.normal(0.0, 5.0, 6),
    )


def held(node: IntakeNode) -> dict[str, Any]:
    """What the node holds of each topic: stamps and values, arrays as their bytes (bit for
    bit, the sign of a zero included)."""

    def plain(value: Any) -> Any:
        if value is None:
            return None
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        if isinstance(value, np.ndarray):
            return (value.dtype.str, value.shape, value.tobytes())
        return [plain(value.position), plain(value.rotation), plain(value.twist)]

    return {
        topic: (s.stamp_ns, s.refused_stamp_ns, plain(s.value)) for topic, s in node.latest.items()
    }


def feed(nodes: list[IntakeNode], data: bytes) -> None:
    for node in nodes:
        callback(node)(data)


def test_the_whole_image_stores_what_the_parts_store(nodes: list[IntakeNode]) -> None:
    rng = np.random.default_rng(3)
    images = SensorImages(nodes[0].all_joints, nodes[0].arm_names)
    for k in range(1, 40):
        m = measurement(rng)
        if k % 5 == 0:  # a zero of either sign, and a value no tick reads (the effort) not finite
            m.arms[0].q[2], m.arms[1].wrench_on_object[0] = -0.0, 0.0
            m.arms[1].effort[3] = np.nan
        feed(nodes, images.fill(k * PERIOD_NS, m))
        assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].ticks == nodes[1].ticks == [k * PERIOD_NS for k in range(1, 40)]
    assert nodes[0].taken_whole == 38  # all but the first (deserialized: a new layout)


def test_the_arms_and_joints_in_another_order_are_taken_each_to_its_own(
    nodes: list[IntakeNode],
) -> None:
    """/sim/sensors listing the arms last first and each arm's joints backwards holds what the
    node's own order holds: each value gathered to its own joint and arm."""
    rng = np.random.default_rng(8)
    node, other = nodes
    other.inputs.take_whole = True
    straight = SensorImages(node.all_joints, node.arm_names)
    names = [j for joints in node.config.arm_joints[::-1] for j in joints[::-1]]
    backwards = SensorImages(names, node.arm_names[::-1])
    for k in range(1, 6):
        m = measurement(rng)
        arms = [
            ArmMeasurement(
                a.q[::-1].copy(), a.qdot[::-1].copy(), a.effort[::-1].copy(), a.wrench_on_object
            )
            for a in m.arms[::-1]
        ]
        turned = Measurement(
            arms, m.object_position, m.object_rotation, m.object_twist, m.contact_wrench
        )
        callback(node)(straight.fill(k * PERIOD_NS, m))
        callback(other)(backwards.fill(k * PERIOD_NS, turned))
        assert held(node) == held(other)
    assert node.taken_whole == other.taken_whole == 4


def test_what_the_whole_image_cannot_take_goes_to_the_parts(nodes: list[IntakeNode]) -> None:
    """Each case after two good ticks (the layout is then the image's), in a fresh pair."""
    rng = np.random.default_rng(4)
    images = SensorImages(nodes[0].all_joints, nodes[0].arm_names)
    bundle = images.bundle
    for k in (1, 2):
        feed(nodes, images.fill(k * PERIOD_NS, measurement(rng)))

    # The odometry a tick behind the other parts: taken with its own stamp.
    data = images.fill(3 * PERIOD_NS, measurement(rng))
    bundle.stamp("object_odom.header.stamp").set_ns(2 * PERIOD_NS + 500_000)
    feed(nodes, bundle.tobytes())
    assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].latest[topics.OBJECT_ODOM].stamp_ns == 2 * PERIOD_NS + 500_000

    # A non-finite wrench: that topic alone refused, by name.
    m = measurement(rng)
    m.arms[1].wrench_on_object[4] = np.nan
    feed(nodes, images.fill(4 * PERIOD_NS, m))
    assert held(nodes[0]) == held(nodes[1])
    right = nodes[0].latest[topics.ft_wrench(nodes[0].arm_names[1])]
    assert right.refused_stamp_ns == 4 * PERIOD_NS and right.stamp_ns == 3 * PERIOD_NS
    assert nodes[0].latest[topics.JOINT_STATES].stamp_ns == 4 * PERIOD_NS

    # A zero quaternion: the odometry refused.
    data = images.fill(5 * PERIOD_NS, measurement(rng))
    bundle.quaternion("object_odom.pose.pose.orientation")[:] = 0.0
    feed(nodes, bundle.tobytes())
    assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].latest[topics.OBJECT_ODOM].refused_stamp_ns == 5 * PERIOD_NS

    # A joint position infinite, then the body twist NaN: /joint_states, then the odometry
    # refused, the other parts taken.
    m = measurement(rng)
    m.arms[0].q[1] = np.inf
    feed(nodes, images.fill(6 * PERIOD_NS, m))
    assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].latest[topics.JOINT_STATES].refused_stamp_ns == 6 * PERIOD_NS
    m = measurement(rng)
    m.object_twist[4] = np.nan
    data = images.fill(7 * PERIOD_NS, m)
    feed(nodes, data)
    assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].latest[topics.OBJECT_ODOM].refused_stamp_ns == 7 * PERIOD_NS
    assert nodes[0].taken_whole == 1  # tick 2 alone: every other one above went to the parts

    # The same tick again (the bridge re-sends one it got no answer for): not a new tick, but
    # its command sent again, by either path.
    data = images.fill(8 * PERIOD_NS, measurement(rng))
    feed(nodes, data)
    sent = [node.commands.sent for node in nodes]
    feed(nodes, data)
    assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].ticks == nodes[1].ticks
    assert [node.commands.sent for node in nodes] == [n + 1 for n in sent]
    assert nodes[0].taken_whole == 2

    # Sensor time back by more than a second (a restarted simulator): started over. (The
    # parts stored before /joint_states are forgotten with the old run's, so the first tick
    # after the restart waits for its next sample, either way.)
    for k in (9, 2000, 10, 11):
        feed(nodes, images.fill(k * PERIOD_NS, measurement(rng)))
        assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].ticks == nodes[1].ticks
    assert nodes[0].ticks[-2:] == [2000 * PERIOD_NS, 11 * PERIOD_NS]


class TickingNode(MicNode):
    """A mic_node that runs its ticks, noting the desired motion each one used."""

    def __init__(self, context: Context) -> None:
        super().__init__(
            context=context,
            parameter_overrides=[
                Parameter("scenario", value="dual_arm_box"),
                Parameter("sensor_input", value="sim_sensors"),
            ],
        )
        self.desired: list[tuple[int, Any]] = []
        cycle, tick = self.cycle, self.cycle.tick

        def noted(stamp: int) -> None:
            tick(stamp)
            self.desired.append((stamp, cycle.desired))

        cycle.tick = noted  # type: ignore[method-assign]


def test_each_tick_uses_the_desired_motion_at_its_own_stamp(rclpy_context: Context) -> None:
    """The desired motion is sampled ahead, for the next sensor period, once a command is out:
    a tick at another stamp, or after the trajectory was replaced, samples its own."""
    node = TickingNode(rclpy_context)
    try:
        rng = np.random.default_rng(6)
        images = SensorImages(node.all_joints, node.arm_names)
        first = node.cycle.trajectory
        # In dual_arm_box's motion (from 0.5 s on): a sample missed after 1003, the trajectory
        # replaced at 1006.
        ticks = (1001, 1002, 1003, 1005, 1006, 1007)
        for k in ticks:
            if k == 1006:
                node.cycle.replace_trajectory(
                    MinimumJerk(np.zeros(3), np.ones(3), duration=1.0, t0=0.9)
                )
            callback(node)(images.fill(k * PERIOD_NS, measurement(rng)))
        assert [stamp for stamp, _ in node.desired] == [k * PERIOD_NS for k in ticks]
        for stamp, desired in node.desired:
            trajectory = first if stamp < 1006 * PERIOD_NS else node.cycle.trajectory
            expected = trajectory.sample(stamp * 1e-9)
            for name in ("position", "rotation", "twist", "accel"):
                assert getattr(desired, name).tolist() == getattr(expected, name).tolist()
        assert node.desired[-1][1].position.tolist() != first.sample(1.007).position.tolist()
    finally:
        node.destroy_node()


class StateNode(TickingNode):
    """A mic_node that keeps, for each tick, what it published on /mic/state and what the
    tick computed."""

    def __init__(self, context: Context) -> None:
        super().__init__(context)
        self.published: list[tuple[Any, Any, float, MicState, dict[str, Any]]] = []

    def send(self, stamp: int, result: StepResult, compute_s: float) -> None:
        super().send(stamp, result, compute_s)
        state = deserialize_message(self._state.image.tobytes(), MicState)
        held = {topic: s.value for topic, s in self.latest.items()}
        self.published.append(
            (np.concatenate(result.efforts), result.output, compute_s, state, held)
        )


def vector(v: Any) -> list[float]:
    return [v.x, v.y, v.z]


def wrench_list(w: Any) -> list[float]:
    return vector(w.force) + vector(w.torque)


def test_mic_state_holds_what_the_tick_computed(rclpy_context: Context) -> None:
    """Each field of /mic/state (written in one scatter) against the tick's own values; a
    safe-output tick (stale odometry) zeroes the law's diagnostics and keeps the grasp's."""
    node = StateNode(rclpy_context)
    try:
        rng = np.random.default_rng(7)
        images = SensorImages(node.all_joints, node.arm_names)
        odom_stamp = images.bundle.stamp("object_odom.header.stamp")
        for k in (1001, 1002, 1003, 1004, 1100):
            images.fill(k * PERIOD_NS, measurement(rng))
            if k == 1100:  # the odometry still of tick 1004, 96 ms old: stale (timeout 50 ms)
                odom_stamp.set_ns(1004 * PERIOD_NS)
            callback(node)(images.bundle.tobytes())
        assert len(node.published) == 5
        for k, (effort, output, compute_s, state, held) in enumerate(node.published[:4]):
            d = output.diagnostics
            stamp = (1001 + k) * PERIOD_NS
            assert state.header.stamp.sec * 10**9 + state.header.stamp.nanosec == stamp
            assert list(state.effort_commanded) == effort.tolist()
            assert (
                list(state.effort_unsaturated)
                == np.concatenate(output.efforts_unsaturated).tolist()
            )
            assert list(state.effort_saturated) == np.concatenate(output.saturated).tolist()
            assert state.compute_time_s == compute_s
            obj = held[topics.OBJECT_ODOM]
            assert vector(state.object_pose.position) == obj.position.tolist()
            orientation = state.object_pose.orientation
            q = [orientation.x, orientation.y, orientation.z, orientation.w]
            np.testing.assert_allclose(
                rotation_from_quaternion(np.array(q)), obj.rotation, atol=1e-12
            )
            desired = node.desired[k][1]
            assert vector(state.object_pose_desired.position) == desired.position.tolist()
            assert vector(state.object_position_error) + vector(state.object_orientation_error) == (
                d.object_error.tolist()
            )
            assert (
                vector(state.object_twist_error.linear) + vector(state.object_twist_error.angular)
                == d.object_error_rate.tolist()
            )
            assert (
                wrench_list(state.contact_wrench_estimated) == d.contact_wrench_estimated.tolist()
            )
            assert wrench_list(state.object_wrench_required) == d.object_wrench_required.tolist()
            assert state.grasp_condition_number == d.grasp_condition_number
            assert state.grasp_regularization == d.grasp_regularization
            assert list(state.jacobian_damping) == d.jacobian_damping.tolist()
            for i in range(len(node.arm_names)):
                assert wrench_list(state.ee_wrench_required[i]) == d.ee_wrench_required[i].tolist()
                assert wrench_list(state.ee_wrench_internal[i]) == d.ee_wrench_internal[i].tolist()
                assert vector(state.ee_position_error[i]) == d.ee_error[i, :3].tolist()
                assert vector(state.ee_orientation_error[i]) == d.ee_error[i, 3:].tolist()
                measured = held[topics.ft_wrench(node.arm_names[i])]
                assert wrench_list(state.ee_wrench_measured[i]) == measured.tolist()
        assert any(abs(e) > 1.0 for e in node.published[3][0])

        effort, output, _, state, _ = node.published[4]
        assert output is None and state.status & MicState.STATUS_STALE_SENSORS
        assert list(state.effort_unsaturated) == list(state.effort_commanded) == effort.tolist()
        assert not any(state.effort_saturated)
        assert vector(state.object_position_error) == [0.0, 0.0, 0.0]
        assert wrench_list(state.ee_wrench_required[1]) == [0.0] * 6
        assert list(state.jacobian_damping) == [0.0, 0.0]
        last = node.published[3][1].diagnostics
        assert state.grasp_condition_number == last.grasp_condition_number
    finally:
        node.destroy_node()


def test_every_mic_state_field_gets_its_own_value(rclpy_context: Context) -> None:
    """A tick's output with a distinct number in every element, written into /mic/state:
    each field reads back its own (a reordering of the one scatter's index would not)."""
    node = TickingNode(rclpy_context)
    try:
        n, joints = len(node.arm_names), len(node.all_joints)
        counter = iter(range(1, 10_000))

        def distinct(*shape: int) -> np.ndarray:
            size = int(np.prod(shape))
            return np.array([next(counter) + 0.5 for _ in range(size)]).reshape(shape)

        d = Diagnostics(
            object_error=distinct(6),
            object_error_rate=distinct(6),
            object_accel_commanded=distinct(6),
            contact_wrench_estimated=distinct(6),
            object_wrench_required=distinct(6),
            ee_wrench_required=distinct(n, 6),
            ee_wrench_internal=distinct(n, 6),
            ee_error=distinct(n, 6),
            ee_error_rate=distinct(n, 6),
            jacobian_damping=distinct(n),
            grasp_condition_number=float(next(counter)),
            grasp_regularization=float(next(counter)),
        )
        sizes = [len(j) for j in node.config.arm_joints]
        unsaturated = [distinct(k) for k in sizes]
        saturated = [np.arange(k) % 3 == 1 for k in sizes]
        output = ControlOutput([distinct(k) for k in sizes], unsaturated, saturated, d)
        effort = distinct(joints)
        position, measured = distinct(3), [distinct(6) for _ in range(n)]
        node.latest[topics.OBJECT_ODOM].value = ObjectState(position, np.eye(3), distinct(6))
        for arm, wrench in zip(node.arm_names, measured, strict=True):
            node.latest[topics.ft_wrench(arm)].value = wrench
        desired = node.cycle.trajectory.sample(1.2)

        def fill(stamp: int, result: StepResult, compute_s: float) -> None:
            wrenches = [node.latest[topics.ft_wrench(arm)].value for arm in node.arm_names]
            obj = node.latest[topics.OBJECT_ODOM].value
            node._state.fill(stamp, 0, effort, result, compute_s, obj, desired, wrenches)

        fill(1_234_000_000, StepResult([], output, 0), 0.25)
        state = deserialize_message(node._state.image.tobytes(), MicState)

        assert list(state.effort_commanded) == effort.tolist()
        assert list(state.effort_unsaturated) == np.concatenate(unsaturated).tolist()
        assert list(state.effort_saturated) == np.concatenate(saturated).tolist()
        assert state.status & MicState.STATUS_EFFORT_SATURATED and state.status & (
            MicState.STATUS_JACOBIAN_DAMPED
        )
        assert vector(state.object_pose.position) == position.tolist()
        o = state.object_pose.orientation
        assert [o.x, o.y, o.z, o.w] == [0.0, 0.0, 0.0, 1.0]
        assert vector(state.object_pose_desired.position) == desired.position.tolist()
        o = state.object_pose_desired.orientation
        assert [o.x, o.y, o.z, o.w] == [0.0, 0.0, 0.0, 1.0]
        assert vector(state.object_position_error) + vector(state.object_orientation_error) == (
            d.object_error.tolist()
        )
        twist = state.object_twist_error
        assert vector(twist.linear) + vector(twist.angular) == d.object_error_rate.tolist()
        assert wrench_list(state.contact_wrench_estimated) == d.contact_wrench_estimated.tolist()
        assert wrench_list(state.object_wrench_required) == d.object_wrench_required.tolist()
        assert list(state.jacobian_damping) == d.jacobian_damping.tolist()
        assert state.grasp_condition_number == d.grasp_condition_number
        assert state.grasp_regularization == d.grasp_regularization
        assert state.compute_time_s == 0.25
        for i in range(n):
            assert wrench_list(state.ee_wrench_required[i]) == d.ee_wrench_required[i].tolist()
            assert wrench_list(state.ee_wrench_internal[i]) == d.ee_wrench_internal[i].tolist()
            assert wrench_list(state.ee_wrench_measured[i]) == measured[i].tolist()
            assert vector(state.ee_position_error[i]) == d.ee_error[i, :3].tolist()
            assert vector(state.ee_orientation_error[i]) == d.ee_error[i, 3:].tolist()

        # A safe-output tick after it: the law's diagnostics zero, the grasp's numbers kept.
        fill(1_235_000_000, StepResult([], None, MicState.STATUS_STALE_SENSORS), 0.5)
        state = deserialize_message(node._state.image.tobytes(), MicState)
        assert list(state.effort_unsaturated) == effort.tolist() and not any(state.effort_saturated)
        for zeroed in (
            vector(state.object_position_error) + vector(state.object_orientation_error),
            vector(state.object_twist_error.linear) + vector(state.object_twist_error.angular),
            wrench_list(state.contact_wrench_estimated),
            wrench_list(state.object_wrench_required),
            list(state.jacobian_damping),
            *(wrench_list(w) for w in (*state.ee_wrench_required, *state.ee_wrench_internal)),
            *(vector(v) for v in (*state.ee_position_error, *state.ee_orientation_error)),
        ):
            assert zeroed == [0.0] * len(zeroed)
        assert (state.grasp_condition_number, state.grasp_regularization) == (
            d.grasp_condition_number,
            d.grasp_regularization,
        )
        assert state.compute_time_s == 0.5 and state.status == MicState.STATUS_STALE_SENSORS
    finally:
        node.destroy_node()
