"""The suite's own interfaces: they import, serialize, and cross process boundaries over DDS."""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message

from harness import HELPERS, Processes
from helpers.publish_mic_state import known_state
from mic_msgs.msg import EffortCommand, MicState, ObjectReference


def test_messages_import_and_define_their_status_bits() -> None:
    assert MicState.STATUS_OK == 0
    bits = [
        MicState.STATUS_STALE_SENSORS,
        MicState.STATUS_INPUT_REJECTED,
        MicState.STATUS_EFFORT_SATURATED,
        MicState.STATUS_GRASP_REGULARIZED,
        MicState.STATUS_JACOBIAN_DAMPED,
        MicState.STATUS_NONFINITE_OUTPUT,
    ]
    assert len(set(bits)) == len(bits)
    assert all(b & (b - 1) == 0 for b in bits)
    assert {"pose", "twist", "accel"} <= set(ObjectReference.get_fields_and_field_types())
    assert EffortCommand.get_fields_and_field_types()["effort"] == "sequence<double>"


def test_mic_state_round_trips_through_rclpy_serialization() -> None:
    original = known_state(7)
    back = deserialize_message(serialize_message(original), MicState)
    assert back == original
    assert list(back.effort_commanded) == [1.5, -2.5]
    assert list(back.effort_saturated) == [False, True]
    assert back.arm_names == ["left", "right"]


def test_object_reference_round_trips_through_rclpy_serialization() -> None:
    ref = ObjectReference()
    ref.pose.position.y = -0.3
    ref.twist.angular.z = 0.5
    ref.accel.linear.x = 2.0
    assert deserialize_message(serialize_message(ref), ObjectReference) == ref


@pytest.mark.ros
def test_mic_messages_cross_two_processes_over_dds(
    procs: Processes, rclpy_context: Context
) -> None:
    publisher = procs.python(HELPERS / "publish_mic_state.py")
    node = rclpy.create_node("mic_msgs_listener", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    states: list[MicState] = []
    refs: list[ObjectReference] = []
    node.create_subscription(MicState, "/mic/state", states.append, 10)
    node.create_subscription(ObjectReference, "/mic/object_reference", refs.append, 10)
    try:
        deadline = time.monotonic() + 20.0
        while (not states or not refs) and time.monotonic() < deadline:
            assert publisher.returncode is None, publisher.output()
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        node.destroy_node()
    assert states, "no MicState arrived from the other process within 20 s"
    assert refs, "no ObjectReference arrived from the other process within 20 s"
    received = states[-1]
    assert received == known_state(received.tick)
    assert refs[-1].pose.position.x == 0.7
    assert refs[-1].accel.linear.z == -9.81
