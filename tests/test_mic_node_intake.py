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
from mic_controller.core.spatial import rotation_from_quaternion, rotation_from_vector
from mic_controller.core.trajectory import MinimumJerk
from mic_controller.mic_node import MicNode
from mic_controller.scenario import load_scenario
from mic_msgs.msg import MicState
from mic_sim_bridge.plants import ArmMeasurement, Measurement
from mic_sim_bridge.sim_node import SensorImages

pytestmark = pytest.mark.ros

SCENARIO = load_scenario("dual_arm_box")
PERIOD_NS = 1_000_000


class IntakeNode(MicNode):
    """A mic_node whose tick only notes its stamp: the law is not what is tested here."""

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
        self.whole = whole

    def _tick(self, stamp: int) -> None:
        self._last_tick_ns = stamp
        self.ticks.append(stamp)

    def _take_bundle(self, bundle: Any) -> bool:
        return self.whole and super()._take_bundle(bundle)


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
    """What the node holds of each topic: stamps and values, arrays as lists (bit for bit)."""

    def plain(value: Any) -> Any:
        if value is None:
            return None
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        if isinstance(value, np.ndarray):
            return value.tolist()
        return [value.position.tolist(), value.rotation.tolist(), value.twist.tolist()]

    return {
        topic: (s.stamp_ns, s.refused_stamp_ns, plain(s.value)) for topic, s in node.latest.items()
    }


def feed(nodes: list[IntakeNode], data: bytes) -> None:
    for node in nodes:
        callback(node)(data)


def test_the_whole_image_stores_what_the_parts_store(nodes: list[IntakeNode]) -> None:
    rng = np.random.default_rng(3)
    images = SensorImages(nodes[0].all_joints, nodes[0].arm_names)
    whole_taken = 0
    for k in range(1, 40):
        data = images.fill(k * PERIOD_NS, measurement(rng))
        before = nodes[0].ticks[:]
        feed(nodes, data)
        assert held(nodes[0]) == held(nodes[1])
        whole_taken += nodes[0].ticks != before
    assert nodes[0].ticks == nodes[1].ticks == [k * PERIOD_NS for k in range(1, 40)]
    assert whole_taken == 39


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

    # The same tick again (the bridge re-sends one it got no answer for): not a new tick.
    feed(nodes, data)
    assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].ticks == nodes[1].ticks

    # Sensor time back by more than a second (a restarted simulator): started over. (The
    # parts stored before /joint_states are forgotten with the old run's, so the first tick
    # after the restart waits for its next sample, either way.)
    for k in (6, 2000, 7, 8):
        feed(nodes, images.fill(k * PERIOD_NS, measurement(rng)))
        assert held(nodes[0]) == held(nodes[1])
    assert nodes[0].ticks == nodes[1].ticks
    assert nodes[0].ticks[-2:] == [2000 * PERIOD_NS, 8 * PERIOD_NS]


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

    def _tick(self, stamp: int) -> None:
        super()._tick(stamp)
        self.desired.append((stamp, self._desired))


def test_each_tick_uses_the_desired_motion_at_its_own_stamp(rclpy_context: Context) -> None:
    """The desired motion is sampled ahead, for the next sensor period, once a command is out:
    a tick at another stamp, or after the trajectory was replaced, samples its own."""
    node = TickingNode(rclpy_context)
    try:
        rng = np.random.default_rng(6)
        images = SensorImages(node.all_joints, node.arm_names)
        first = node.trajectory
        # In dual_arm_box's motion (from 0.5 s on): a sample missed after 1003, the trajectory
        # replaced at 1006.
        ticks = (1001, 1002, 1003, 1005, 1006, 1007)
        for k in ticks:
            if k == 1006:
                node.trajectory = MinimumJerk(np.zeros(3), np.ones(3), duration=1.0, t0=0.9)
            callback(node)(images.fill(k * PERIOD_NS, measurement(rng)))
        assert [stamp for stamp, _ in node.desired] == [k * PERIOD_NS for k in ticks]
        for stamp, desired in node.desired:
            trajectory = first if stamp < 1006 * PERIOD_NS else node.trajectory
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

    def _publish(
        self, stamp: int, efforts: list[np.ndarray], output: Any, status: int, compute_s: float
    ) -> None:
        super()._publish(stamp, efforts, output, status, compute_s)
        state = deserialize_message(self._state.image.tobytes(), MicState)
        held = {topic: s.value for topic, s in self.latest.items()}
        self.published.append((np.concatenate(efforts), output, compute_s, state, held))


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
