"""mic_node's /sim/sensors intake in one process: the bytes sim_node writes, handed to the
subscription's callback, taken whole (one gather, one finite check) or part by part.

The whole-image path must store exactly what the per-part readers store, and leave every
sample it does not take -- parts of different stamps, a non-finite value, a zero quaternion,
a re-sent tick -- to them, so that each is refused (or taken) as before, naming its topic."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from rclpy.context import Context
from rclpy.parameter import Parameter

from mic_controller import topics
from mic_controller.core.spatial import rotation_from_vector
from mic_controller.mic_node import MicNode
from mic_controller.scenario import load_scenario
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


def callback(node: IntakeNode) -> Any:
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
