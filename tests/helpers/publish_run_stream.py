"""Test helper process: publish the topic stream of a dual-arm run with known values.

Per tick i (sim time t = i * 1 ms): /clock, /joint_states (14 joints), two
/<arm>/ft_sensor/wrench, /object/odom, /sim/contact_wrench, /mic/effort_command,
/mic/state, two /<arm>/effort_controller/commands (10 messages), and /sim/status every
``STATUS_EVERY`` ticks. Every field is a function of i (:class:`RunStream`), so a test
rebuilds exactly what was published, and every message carries its tick number
(:func:`tick_of` reads it back).

    publish_run_stream.py --rate HZ --ticks N [--depth N] [--wait-subscribers S]
                          [--wait-for TOPIC ...] [--ack-timeout S]

Waits until every publisher (or those of --wait-for) is matched (the recorder discovered
the topics), publishes N ticks at HZ on the wall clock (reliable, keep last --depth),
waits (at most --ack-timeout) for the reliable acknowledgements and prints one JSON line:
{"published": {topic: count}, "tick_wall_ns": [...], "tick_published_ns": [...], "ticks": N,
"rate_hz": HZ, "elapsed_s": S}: per tick the wall time [ns] before its first and after its
last publish. SIGINT ends it early (the JSON still says what was published).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import struct
import sys
import time
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3, Wrench, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from mic_msgs.msg import EffortCommand, MicState, SimStatus

ARMS = ("left", "right")
JOINTS = tuple(f"{arm}_joint_{k}" for arm in ARMS for k in range(1, 8))
DT_NS = 1_000_000  # sim time step [ns]
STATUS_EVERY = 100


def stamp(i: int) -> Time:
    """Sim time of tick i."""
    ns = i * DT_NS
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class RunStream:
    """The messages of tick i; the objects are reused (fields overwritten) for speed."""

    def __init__(self) -> None:
        self.clock = Clock()
        self.joints = JointState()
        self.joints.header.frame_id = ""
        self.joints.name = list(JOINTS)
        self.ft = {arm: WrenchStamped() for arm in ARMS}
        for msg in self.ft.values():
            msg.header.frame_id = "world"
        self.odom = Odometry()
        self.odom.header.frame_id = "world"
        self.odom.child_frame_id = "object"
        self.contact = WrenchStamped()
        self.contact.header.frame_id = "world"
        self.command = EffortCommand()
        self.command.joint_names = list(JOINTS)
        self.state = MicState()
        s = self.state
        s.header.frame_id = "world"
        s.law = "mic"
        s.estimator = "fd1"
        s.arm_names = list(ARMS)
        s.joint_names = list(JOINTS)
        s.ee_wrench_required = [Wrench(), Wrench()]
        s.ee_wrench_internal = [Wrench(), Wrench()]
        s.ee_wrench_measured = [Wrench(), Wrench()]
        s.jacobian_damping = [0.0, 0.0]
        self.arm_commands = {arm: Float64MultiArray() for arm in ARMS}
        self.status = SimStatus()
        self.status.mode = "lockstep"
        self.status.scenario = "dual_arm_box"

    def at(self, i: int) -> list[tuple[str, Any]]:
        """(topic, message) of tick i, in publishing order."""
        t = i * DT_NS * 1e-9
        st = stamp(i)
        self.clock.clock = st
        q = [0.1 * j + 1e-3 * i for j in range(14)]
        self.joints.header.stamp = st
        self.joints.position = q
        self.joints.velocity = [1e-3 * j for j in range(14)]
        self.joints.effort = [float(j - 7) + 0.5 * math.sin(t) for j in range(14)]
        out: list[tuple[str, Any]] = [("/clock", self.clock), ("/joint_states", self.joints)]
        for k, arm in enumerate(ARMS):
            w = self.ft[arm]
            w.header.stamp = st
            w.wrench.force.x = (1.0 if k == 0 else -1.0) * (20.0 + 1e-3 * i)
            w.wrench.torque.z = 0.01 * k
            out.append((f"/{arm}/ft_sensor/wrench", w))
        self.odom.header.stamp = st
        self.odom.pose.pose.position.x = 0.5 + 1e-4 * i
        self.odom.pose.pose.orientation.w = 1.0
        self.odom.twist.twist.linear.x = 0.1
        out.append(("/object/odom", self.odom))
        fc = -50.0 - 5.0 * math.sin(2.0 * math.pi * 4.0 * t) if t >= 0.5 else 0.0
        self.contact.header.stamp = st
        self.contact.wrench.force.x = fc
        out.append(("/sim/contact_wrench", self.contact))
        efforts = [0.5 * j - 3.0 + 1e-3 * i for j in range(14)]
        self.command.header.stamp = st
        self.command.effort = efforts
        out.append(("/mic/effort_command", self.command))
        s = self.state
        s.header.stamp = st
        s.tick = i
        s.status = MicState.STATUS_EFFORT_SATURATED if i % 10 == 0 else MicState.STATUS_OK
        s.object_pose_desired.position.x = 0.5 + 1.1e-4 * i
        s.object_pose_desired.orientation.w = 1.0
        s.object_pose.position.x = self.odom.pose.pose.position.x
        s.object_pose.orientation.w = 1.0
        s.object_position_error.x = 1e-5 * i
        s.contact_wrench_estimated.force.x = fc + 0.5
        s.grasp_condition_number = 2.0
        for k in range(2):
            s.ee_wrench_internal[k].force.x = (1.0 if k == 0 else -1.0) * 15.0
            s.ee_wrench_required[k].force.x = 5.0 * k
        s.ee_position_error = [Vector3(x=1e-4), Vector3(x=-1e-4)]
        s.ee_orientation_error = [Vector3(), Vector3()]
        s.effort_commanded = efforts
        s.effort_unsaturated = efforts
        s.effort_saturated = [i % 10 == 0 and j == 3 for j in range(14)]
        s.compute_time_s = 1e-4
        out.append(("/mic/state", s))
        for k, arm in enumerate(ARMS):
            cmd = self.arm_commands[arm]
            cmd.data = efforts[7 * k : 7 * k + 7]
            out.append((f"/{arm}/effort_controller/commands", cmd))
        if i % STATUS_EVERY == 0:
            self.status.header.stamp = st
            self.status.tick = i
            self.status.commands_accepted = 2 * i
            out.append(("/sim/status", self.status))
        return out


TYPES: dict[str, Any] = {
    "/clock": Clock,
    "/joint_states": JointState,
    "/left/ft_sensor/wrench": WrenchStamped,
    "/right/ft_sensor/wrench": WrenchStamped,
    "/object/odom": Odometry,
    "/sim/contact_wrench": WrenchStamped,
    "/mic/effort_command": EffortCommand,
    "/mic/state": MicState,
    "/left/effort_controller/commands": Float64MultiArray,
    "/right/effort_controller/commands": Float64MultiArray,
    "/sim/status": SimStatus,
}


_STAMP = struct.Struct("<iI")  # the first field after the CDR header: a header's or /clock's stamp


def tick_of(topic: str, data: bytes) -> int:
    """The tick number of a message of the stream, from its CDR bytes: the stamp, or for the
    per-arm commands (no stamp) their first effort, 0.5 * 7 k - 3 + 1e-3 i for arm k."""
    if TYPES[topic] is Float64MultiArray:
        arm = next(k for k, a in enumerate(ARMS) if topic == f"/{a}/effort_controller/commands")
        first = deserialize_message(data, Float64MultiArray).data[0]
        return round((first - (3.5 * arm - 3.0)) * 1000.0)
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return (sec * 1_000_000_000 + nanosec) // DT_NS


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--rate", type=float, default=1000.0, help="ticks per second (wall clock)")
    p.add_argument("--ticks", type=int, default=1000)
    p.add_argument("--depth", type=int, default=10, help="publisher queue depth (keep last)")
    p.add_argument("--wait-subscribers", type=float, default=20.0, help="at most [s]")
    p.add_argument(
        "--wait-for",
        action="append",
        default=None,
        metavar="TOPIC",
        help="wait for subscribers on these topics only (default: all)",
    )
    p.add_argument("--ack-timeout", type=float, default=3.0, help="total wait for acks [s]")
    args = p.parse_args()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    node = rclpy.create_node("run_stream_publisher")
    qos = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {topic: node.create_publisher(kind, topic, qos) for topic, kind in TYPES.items()}
    deadline = time.monotonic() + args.wait_subscribers
    while not stop["now"] and time.monotonic() < deadline:
        waited = args.wait_for or list(pubs)
        if all(pubs[topic].get_subscription_count() > 0 for topic in waited):
            break
        rclpy.spin_once(node, timeout_sec=0.05)
    else:
        print("publish_run_stream: not every topic was subscribed in time", file=sys.stderr)
    time.sleep(0.5)  # matched here is not yet matched there: let the readers see us too
    print("publishing", flush=True, file=sys.stderr)
    stream = RunStream()
    published = dict.fromkeys(TYPES, 0)
    tick_wall_ns: list[int] = []
    tick_published_ns: list[int] = []
    period = 1.0 / args.rate
    start = time.monotonic()
    for i in range(args.ticks):
        if stop["now"]:
            break
        delay = start + i * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        tick_wall_ns.append(time.time_ns())
        for topic, msg in stream.at(i):
            pubs[topic].publish(msg)
            published[topic] += 1
        tick_published_ns.append(time.time_ns())
    elapsed = time.monotonic() - start
    ack_deadline = time.monotonic() + args.ack_timeout
    for pub in pubs.values():
        left = ack_deadline - time.monotonic()
        if left > 0:
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    print(
        json.dumps(
            {
                "published": published,
                "ticks": len(tick_wall_ns),
                "rate_hz": args.rate,
                "elapsed_s": elapsed,
                "tick_wall_ns": tick_wall_ns,
                "tick_published_ns": tick_published_ns,
            }
        ),
        flush=True,
    )
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
