"""Our CDR decoder reads what rclpy serializes, one message or a whole batch into columns."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Wrench, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from mic_controller.wire.cdr import CdrDecoder, CdrError
from mic_controller.wire.msgdef import message_definition, parse_schema
from mic_msgs.msg import MicState


def decoder(type_name: str) -> CdrDecoder:
    return CdrDecoder(type_name, message_definition(type_name)[1])


def joint_state(i: int, n: int) -> JointState:
    msg = JointState()
    msg.header.stamp.sec = i
    msg.header.stamp.nanosec = 1000 * i
    msg.header.frame_id = "f" * (i % 3)  # different string lengths: different layouts
    msg.name = [f"j{k}" for k in range(n)]
    msg.position = [0.5 * k + i for k in range(n)]
    msg.effort = [-float(k) for k in range(n)]
    return msg


def test_one_message_decodes_to_the_values_rclpy_serialized() -> None:
    msg = WrenchStamped()
    msg.header.frame_id = "world"
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    msg.wrench.force.x, msg.wrench.torque.z = -42.5, 0.25
    out = decoder("geometry_msgs/msg/WrenchStamped").decode(serialize_message(msg))
    assert out["header"] == {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "world"}
    assert out["wrench"]["force"] == {"x": -42.5, "y": 0.0, "z": 0.0}
    assert out["wrench"]["torque"]["z"] == 0.25


def test_a_batch_with_several_layouts_comes_back_in_order_padded_with_nan() -> None:
    msgs = [joint_state(i, 2 + i % 4) for i in range(40)]
    tab = decoder("sensor_msgs/msg/JointState").table(
        [serialize_message(m) for m in msgs],
        ["header.stamp.sec", "header.stamp.nanosec", "position", "effort"],
    )
    assert list(tab["header.stamp.sec"]) == list(range(40))
    assert list(tab["header.stamp.nanosec"]) == [1000 * i for i in range(40)]
    assert tab["position"].shape == (40, 5)
    for i, m in enumerate(msgs):
        n = len(m.position)
        assert list(tab["position"][i, :n]) == list(m.position)
        assert np.isnan(tab["position"][i, n:]).all()
        assert list(tab["effort"][i, :n]) == list(m.effort)


def test_sequences_of_structs_and_bool_arrays_of_the_controller_state() -> None:
    msgs = []
    for i in range(12):
        s = MicState()
        s.tick = i
        arms = 1 + i % 3
        s.arm_names = [f"arm{k}" for k in range(arms)]
        s.ee_wrench_internal = [Wrench() for _ in range(arms)]
        for k, w in enumerate(s.ee_wrench_internal):
            w.force.y = 10.0 * k + i
        s.effort_saturated = [k == i % 4 for k in range(4)]
        s.compute_time_s = 1e-4 * i
        msgs.append(s)
    d = decoder("mic_msgs/msg/MicState")
    tab = d.table(
        [serialize_message(s) for s in msgs],
        [
            "tick",
            "ee_wrench_internal[*].force.y",
            "effort_saturated",
            "compute_time_s",
            "ee_wrench_internal[1].force.y",
        ],
    )
    assert list(tab["tick"]) == list(range(12))
    assert tab["effort_saturated"].dtype == bool
    assert [list(r) for r in tab["effort_saturated"]] == [list(s.effort_saturated) for s in msgs]
    for i, s in enumerate(msgs):
        arms = len(s.arm_names)
        assert list(tab["ee_wrench_internal[*].force.y"][i, :arms]) == [
            w.force.y for w in s.ee_wrench_internal
        ]
        second = tab["ee_wrench_internal[1].force.y"][i]
        assert (second == 10.0 + i) if arms > 1 else np.isnan(second)
    assert np.allclose(tab["compute_time_s"], [s.compute_time_s for s in msgs])
    assert d.decode(serialize_message(msgs[5]))["arm_names"] == ["arm0", "arm1", "arm2"]


@settings(max_examples=40, deadline=None)
@given(
    effort=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), max_size=20),
    names=st.lists(st.text(alphabet="abcxyz_", max_size=12), max_size=5),
    frame=st.text(alphabet="abc/", max_size=9),
)
def test_any_joint_state_reads_back(effort: list[float], names: list[str], frame: str) -> None:
    msg = JointState(name=names, effort=effort)
    msg.header.frame_id = frame
    d = decoder("sensor_msgs/msg/JointState")
    data = serialize_message(msg)
    assert d.table([data], ["effort"])["effort"].tolist() == [effort]
    out = d.decode(data)
    assert out["name"] == names and out["header"]["frame_id"] == frame and out["effort"] == effort


def test_a_message_that_is_too_short_is_an_error_not_a_crash() -> None:
    data = serialize_message(joint_state(1, 3))
    with pytest.raises(CdrError):
        decoder("sensor_msgs/msg/JointState").decode(data[: len(data) // 2])
    with pytest.raises(KeyError):
        decoder("sensor_msgs/msg/JointState").table([data], ["no_such_field"])


def test_constants_and_comments_are_not_fields() -> None:
    specs = parse_schema("mic_msgs/msg/MicState", message_definition("mic_msgs/msg/MicState")[1])
    names = [f.name for f in specs["mic_msgs/MicState"].fields]
    assert "STATUS_OK" not in names and names[:3] == ["header", "law", "estimator"]
    assert (
        next(f for f in specs["mic_msgs/MicState"].fields if f.name == "ee_wrench_internal").array
        == -1
    )
