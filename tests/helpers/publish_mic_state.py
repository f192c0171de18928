"""Test helper process: publish a known MicState and ObjectReference on a loop until SIGINT."""

from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mic_msgs.msg import MicState, ObjectReference


def known_state(tick: int) -> MicState:
    msg = MicState()
    msg.header.stamp.sec = 12
    msg.header.stamp.nanosec = 345_000_000
    msg.header.frame_id = "world"
    msg.law = "mic"
    msg.estimator = "fd1"
    msg.tick = tick
    msg.status = MicState.STATUS_EFFORT_SATURATED | MicState.STATUS_JACOBIAN_DAMPED
    msg.object_position_error.x = 0.25
    msg.contact_wrench_estimated.force.x = -42.0
    msg.arm_names = ["left", "right"]
    msg.joint_names = ["left_joint_1", "right_joint_1"]
    msg.effort_commanded = [1.5, -2.5]
    msg.effort_saturated = [False, True]
    msg.compute_time_s = 1e-4
    return msg


def main() -> int:
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    node = rclpy.create_node("mic_state_publisher")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    state_pub = node.create_publisher(MicState, "/mic/state", qos)
    ref_pub = node.create_publisher(ObjectReference, "/mic/object_reference", qos)
    tick = 0
    while not stop["now"]:
        state_pub.publish(known_state(tick))
        ref = ObjectReference()
        ref.header.frame_id = "world"
        ref.pose.position.x = 0.7
        ref.pose.orientation.w = 1.0
        ref.accel.linear.z = -9.81
        ref_pub.publish(ref)
        tick += 1
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
