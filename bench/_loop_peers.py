"""Minimal peers for the loop benchmarks, run as separate processes.

    _loop_peers.py echo NAMES      answer every /sim/sensors with a zero EffortCommand (raw CDR in)
    _loop_peers.py pong            echo every /bench/ping back on /bench/pong, raw
    _loop_peers.py ping N SIZE     send N pings of SIZE bytes one at a time; print RTTs [ns] as JSON

All use the EventsExecutor spun with timeouts (its blocking spin() busy-loops in this rclpy).
"""

from __future__ import annotations

import json
import signal
import struct
import sys
import time

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt8MultiArray

from mic_msgs.msg import EffortCommand, SimSensors

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def _stop_flag() -> dict[str, bool]:
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    return stop


def echo(names: list[str]) -> None:
    """A controller that costs nothing: zero efforts for the stamp of each /sim/sensors, the one
    message a lockstep tick of the bridge waits on mic_node for (no decoding: the stamp of its
    first part, the JointState, is the first 8 bytes after the 4-byte CDR encapsulation header)."""
    node = rclpy.create_node("bench_echo")
    pub = node.create_publisher(EffortCommand, "/mic/effort_command", QOS)
    cmd = EffortCommand(joint_names=names, effort=[0.0] * len(names))

    def on_sensors(raw: bytes) -> None:
        sec, nanosec = struct.unpack_from("<iI", raw, 4)
        cmd.header.stamp.sec, cmd.header.stamp.nanosec = sec, nanosec
        pub.publish(cmd)

    node.create_subscription(SimSensors, "/sim/sensors", on_sensors, QOS, raw=True)
    spin(node)


def pong() -> None:
    node = rclpy.create_node("bench_pong")
    pub = node.create_publisher(UInt8MultiArray, "/bench/pong", QOS)
    node.create_subscription(UInt8MultiArray, "/bench/ping", pub.publish, QOS, raw=True)
    spin(node)


def ping(count: int, size: int) -> None:
    """One ping in flight at a time, like a lockstep tick; prints the round-trip times [ns]."""
    node = rclpy.create_node("bench_ping")
    pub = node.create_publisher(UInt8MultiArray, "/bench/ping", QOS)
    got = {"n": 0}
    node.create_subscription(
        UInt8MultiArray, "/bench/pong", lambda _raw: got.update(n=got["n"] + 1), QOS, raw=True
    )
    executor = EventsExecutor()
    executor.add_node(node)
    msg = UInt8MultiArray(data=bytes(size))
    deadline = time.monotonic() + 30.0
    while node.count_subscribers("/bench/ping") == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    for _ in range(50):  # warm up and make sure the path is matched both ways
        expected = got["n"] + 1
        pub.publish(msg)
        while got["n"] < expected and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
    rtts = []
    for _ in range(count):
        expected = got["n"] + 1
        start = time.perf_counter_ns()
        pub.publish(msg)
        while got["n"] < expected:
            executor.spin_once(timeout_sec=0.01)
        rtts.append(time.perf_counter_ns() - start)
    print(json.dumps(rtts))
    executor.shutdown()
    node.destroy_node()


def spin(node: rclpy.node.Node) -> None:
    stop = _stop_flag()
    executor = EventsExecutor()
    executor.add_node(node)
    while not stop["now"]:
        executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    node.destroy_node()


def main() -> int:
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    kind = sys.argv[1]
    if kind == "echo":
        echo(sys.argv[2].split(","))
    elif kind == "pong":
        pong()
    else:
        ping(int(sys.argv[2]), int(sys.argv[3]))
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
