"""mic_controller.wire.image: serialized per-tick messages with numpy views on their fields.

What the nodes rely on: bytes written through the views deserialize (rclpy) to the values
written; a received message is read through the views only when its layout and strings are
the prototype's, and then every numeric field reads what was sent; the same message gives the
same bytes in any process (no uninitialized padding on the wire).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import Vector3, Wrench, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

import mic_controller.wire
from harness import TopicProbe
from mic_controller.wire.image import WireImage
from mic_msgs.msg import EffortCommand, MicState

NAMES = [f"left_joint_{i}" for i in range(1, 8)] + [f"right_joint_{i}" for i in range(1, 8)]


def joint_state(names: list[str] = NAMES, frame: str = "world") -> JointState:
    n = len(names)
    msg = JointState(name=names, position=[0.0] * n, velocity=[0.0] * n, effort=[0.0] * n)
    msg.header.frame_id = frame
    return msg


def test_values_written_through_the_views_are_what_rclpy_deserializes() -> None:
    image = WireImage(joint_state())
    rng = np.random.default_rng(1)
    q, qd, tau = rng.normal(size=(3, 14))
    image.field("position")[:] = q
    image.field("velocity")[:] = qd
    image.field("effort")[:] = tau
    image.stamp().set_ns(12_345_678_901)
    msg = deserialize_message(image.tobytes(), JointState)
    assert list(msg.name) == NAMES and msg.header.frame_id == "world"
    np.testing.assert_array_equal(msg.position, q)
    np.testing.assert_array_equal(msg.velocity, qd)
    np.testing.assert_array_equal(msg.effort, tau)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345_678_901)


def test_nested_blocks_and_sequences_of_messages() -> None:
    odom = WireImage(Odometry(child_frame_id="object"))
    odom.quaternion("pose.pose.orientation")[:] = [0.0, 0.0, 0.6, 0.8]
    odom.vector3("twist.twist.angular")[:] = [1.0, 2.0, 3.0]
    odom.pose("pose.pose")[:3] = [4.0, 5.0, 6.0]
    assert odom.pose("pose.pose").tolist() == [4.0, 5.0, 6.0, 0.0, 0.0, 0.6, 0.8]
    assert odom.twist("twist.twist").tolist() == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]
    got = deserialize_message(odom.tobytes(), Odometry)
    assert (got.pose.pose.orientation.z, got.pose.pose.orientation.w) == (0.6, 0.8)
    assert (got.twist.twist.angular.x, got.twist.twist.angular.z) == (1.0, 3.0)
    assert got.child_frame_id == "object"
    assert (got.pose.pose.position.x, got.pose.pose.position.z) == (4.0, 6.0)

    state = MicState(arm_names=["left", "right"], joint_names=NAMES)
    state.ee_wrench_required = [Wrench(), Wrench()]
    state.ee_position_error = [Vector3(), Vector3()]
    state.effort_saturated = [False] * 14
    image = WireImage(state)
    image.wrench("ee_wrench_required[1]")[:] = np.arange(6.0)
    image.vector3("ee_position_error[0]")[:] = [7.0, 8.0, 9.0]
    image.field("effort_saturated")[3] = True
    image.field("status")[0] = MicState.STATUS_JACOBIAN_DAMPED
    msg = deserialize_message(image.tobytes(), MicState)
    assert msg.ee_wrench_required[1].torque.z == 5.0 and msg.ee_wrench_required[0].force.x == 0.0
    assert msg.ee_position_error[0].z == 9.0
    assert msg.effort_saturated[3] and not any(msg.effort_saturated[:3])
    assert msg.status == MicState.STATUS_JACOBIAN_DAMPED


def test_a_message_with_the_prototype_layout_is_read_in_place() -> None:
    image = WireImage(joint_state())
    sent = joint_state()
    sent.position = list(np.linspace(-1.0, 1.0, 14))
    sent.header.stamp.sec, sent.header.stamp.nanosec = 3, 500
    assert image.load(serialize_message(sent))
    np.testing.assert_array_equal(image.field("position"), sent.position)
    assert image.stamp().get_ns() == 3_000_000_500


@pytest.mark.parametrize(
    "other",
    [
        joint_state(names=[*NAMES[:-1], "right_joint_x"]),  # same length, another name
        joint_state(names=NAMES[:-1]),  # fewer joints
        joint_state(frame="base"),  # another frame id
        JointState(name=NAMES, position=[0.0] * 14),  # velocity and effort missing
    ],
)
def test_any_other_layout_or_text_is_left_to_full_deserialization(other: JointState) -> None:
    image = WireImage(joint_state())
    image.field("position")[:] = 4.0
    assert not image.load(serialize_message(other))
    assert np.all(image.field("position") == 4.0)  # unchanged


def test_the_same_message_gives_the_same_bytes() -> None:
    # rclpy leaves alignment padding uninitialized; an image zeroes it.
    cmd = EffortCommand(joint_names=NAMES, effort=[0.5] * 14)
    a, b = WireImage(cmd).tobytes(), WireImage(cmd).tobytes()
    assert a == b
    assert deserialize_message(a, EffortCommand).effort.tolist() == [0.5] * 14


def test_fields_that_are_not_back_to_back_are_refused_as_one_block() -> None:
    image = WireImage(WrenchStamped())
    assert image.wrench("wrench").shape == (6,)
    with pytest.raises(ValueError, match="not contiguous"):
        image.block(["header.stamp.sec", "wrench.force.x"])
    with pytest.raises(KeyError, match=r"no numeric field 'wrench\.force\.w'"):
        image.field("wrench.force.w")
    assert WireImage(Float64MultiArray(data=[1.0, 2.0])).field("data").tolist() == [1.0, 2.0]


@pytest.mark.ros
@pytest.mark.parametrize(
    "prototype",
    [
        joint_state(),
        JointState(name=["a"], position=[1.0], velocity=[2.0]),  # rclpy pads its bytes here
        Float64MultiArray(data=[1.0, 2.0]),
    ],
    ids=["joint_state_14", "joint_state_1", "float64_multi_array"],
)
def test_what_a_typed_publisher_sends_is_read_in_place(
    prototype: object, probe: TopicProbe
) -> None:
    """A DDS writer sends a message up to its last field; serialize_message may add slack
    after it. An image takes both (a real robot's driver publishes typed messages)."""
    kind = type(prototype)
    received = probe.subscribe("/wire_test", kind, raw=True)
    publisher = probe.publisher("/wire_test", kind)
    assert probe.spin_until(lambda: (publisher.publish(prototype), bool(received))[1], 10.0)
    image = WireImage(prototype)
    wire_bytes = received[0]
    assert image.size == len(wire_bytes) <= len(serialize_message(prototype))
    assert image.load(wire_bytes) and image.load(serialize_message(prototype))
    assert deserialize_message(image.tobytes(), kind) == prototype


def test_the_package_exports_each_name_from_its_module_and_only_the_image_needs_rclpy() -> None:
    """``from mic_controller.wire import X`` gives the defining module's X; the CDR walk, the
    definitions, the field names and the analysis of recordings load no rclpy."""
    for name in mic_controller.wire.__all__:
        value = getattr(mic_controller.wire, name)
        assert value is getattr(sys.modules[f"mic_controller.wire.{_home(name)}"], name)
    code = (
        "import sys\n"
        "import mic_controller.analysis.run, mic_controller.wire.cdr, mic_controller.wire.msgdef\n"
        "from mic_controller.wire import CDR_HEADER, pose_fields, type_name_of\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]", done.stdout


def _home(name: str) -> str:
    """The module of mic_controller.wire that defines ``name`` (its __init__ says)."""
    return mic_controller.wire._EXPORTS[name]
