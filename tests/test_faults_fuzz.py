"""Garbage on every input topic of mic_node (hypothesis): the node stays up, never publishes a
non-finite effort or one beyond the limits, and says what it refused."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.context import Context
from sensor_msgs.msg import JointState

from harness import Proc, Processes, TopicProbe, executable_path
from mic_controller import topics
from mic_msgs.msg import EffortCommand

pytestmark = pytest.mark.ros

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1e308, -1e308, float("nan"), float("inf"), 1e-320]),
)
names = st.one_of(
    st.just(["arm_joint_1"]),
    st.lists(st.sampled_from(["arm_joint_1", "ghost", "", "arm_joint_2"]), max_size=3),
)


@st.composite
def garbage(draw: st.DrawFn) -> tuple[str, dict[str, Any]]:
    topic = draw(
        st.sampled_from(
            [
                topics.JOINT_STATES,
                topics.OBJECT_ODOM,
                topics.ft_wrench("arm"),
                topics.CONTACT_WRENCH,
            ]
        )
    )
    if topic == topics.JOINT_STATES:
        return topic, {
            "name": draw(names),
            "position": draw(st.lists(floats, max_size=3)),
            "velocity": draw(st.lists(floats, max_size=3)),
        }
    if topic == topics.OBJECT_ODOM:
        quat = draw(
            st.one_of(st.just([0.0, 0.0, 0.0, 0.0]), st.lists(floats, min_size=4, max_size=4))
        )
        return topic, {
            "position": draw(st.lists(floats, min_size=3, max_size=3)),
            "quat": quat,
            "twist": draw(st.lists(floats, min_size=6, max_size=6)),
        }
    return topic, {
        "wrench": draw(st.lists(floats, min_size=6, max_size=6)),
        "frame": draw(st.sampled_from(["world", "", "tool0"])),
    }


class Rig:
    def __init__(self, probe: TopicProbe, node: Proc) -> None:
        self.probe, self.node = probe, node
        self.commands = probe.subscribe(topics.EFFORT_COMMAND, EffortCommand)
        self.pub = {
            topics.JOINT_STATES: probe.publisher(topics.JOINT_STATES, JointState),
            topics.OBJECT_ODOM: probe.publisher(topics.OBJECT_ODOM, Odometry),
            topics.ft_wrench("arm"): probe.publisher(topics.ft_wrench("arm"), WrenchStamped),
            topics.CONTACT_WRENCH: probe.publisher(topics.CONTACT_WRENCH, WrenchStamped),
        }
        self.tick = 0

    def send(self, topic: str, fields: dict[str, Any]) -> None:
        sec, nanosec = divmod(self.tick * 1_000_000, 1_000_000_000)
        if topic == topics.JOINT_STATES:
            msg = JointState(
                name=fields["name"], position=fields["position"], velocity=fields["velocity"]
            )
        elif topic == topics.OBJECT_ODOM:
            msg = Odometry()
            p, q, t = fields["position"], fields["quat"], fields["twist"]
            msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = p
            o = msg.pose.pose.orientation
            o.x, o.y, o.z, o.w = q
            tw = msg.twist.twist
            tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z = t
        else:
            msg = WrenchStamped()
            msg.header.frame_id = fields["frame"]
            w = msg.wrench
            w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z = fields["wrench"]
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        self.pub[topic].publish(msg)

    def send_good(self) -> None:
        self.send(
            topics.JOINT_STATES, {"name": ["arm_joint_1"], "position": [-0.2], "velocity": [0.0]}
        )
        self.send(topics.ft_wrench("arm"), {"wrench": [0.0] * 6, "frame": "world"})
        self.send(topics.CONTACT_WRENCH, {"wrench": [0.0] * 6, "frame": "world"})
        self.send(
            topics.OBJECT_ODOM,
            {"position": [0.01, 0.0, 0.0], "quat": [0.0, 0.0, 0.0, 1.0], "twist": [0.0] * 6},
        )
        self.tick += 1


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory, rclpy_context: Context) -> Iterator[Rig]:
    procs = Processes(Path(tmp_path_factory.mktemp("fuzz")))
    probe = TopicProbe(rclpy_context, "fuzz_probe")
    node = procs.start(
        [executable_path("mic_controller", "mic_node"), "--ros-args", "-p", "scenario:=paper_1dof"],
        name="mic_node",
    )
    r = Rig(probe, node)

    def answered() -> bool:
        r.send_good()
        return probe.spin_until(lambda: bool(r.commands), 0.2)

    assert probe.spin_until(answered, 60.0, [node]), node.output()
    try:
        yield r
    finally:
        probe.close()
        procs.stop_all()


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(garbage(), min_size=1, max_size=6))
def test_garbage_on_the_inputs_never_gets_a_bad_effort_out(
    rig: Rig, burst: list[tuple[str, dict[str, Any]]]
) -> None:
    for topic, fields in burst:
        rig.send(topic, fields)
    rig.tick += 1
    rig.send_good()  # and the good samples go on
    before = len(rig.commands)
    assert rig.probe.spin_until(lambda: len(rig.commands) > before, 20.0, [rig.node]), (
        rig.node.output()[-3000:]
    )
    for cmd in rig.commands:
        effort = np.asarray(cmd.effort)
        assert np.all(np.isfinite(effort))
        assert np.all(np.abs(effort) <= 5000.0)  # the URDF's limit of the prismatic joint
    assert rig.node.returncode is None
    assert "Traceback" not in rig.node.output()


def test_the_node_said_what_it_refused(rig: Rig) -> None:
    """Runs after the fuzzer (same module rig): the refusals were named, once per cause."""
    out = rig.node.output()
    assert "sample refused" in out, out[-3000:]
    refused = [line for line in out.splitlines() if "sample refused" in line]
    assert len(refused) == len({line.split("]: ", 1)[-1] for line in refused})  # once per cause
