"""Test helper process: a minimal controller that answers every /joint_states with efforts.

Usage: echo_controller.py ARM:N[,ARM:N...] [--effort VALUE] [--per-arm] [--gravity-scenario NAME]
  ARM:N         arm names and joint counts, in the sim's order
  --effort      constant effort for every joint (default 0)
  --per-arm     answer on /<arm>/effort_controller/commands instead of /mic/effort_command
  --gravity-scenario  compute gravity-compensation efforts with Pinocchio from this scenario's models
  --stop-after  stop answering after this many ticks (the process stays up)
  --pause-for   with --stop-after: resume answering after this many seconds of wall time
  --stall-at    before answering the tick after this many answered, sleep --stall-for seconds
                (once): a controller that is late, not gone
  --from-bundle read /sim/sensors (the joint states in it) instead of /joint_states
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

import numpy as np
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from mic_controller import topics
from mic_msgs.msg import EffortCommand, SimSensors


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("arms")
    parser.add_argument("--effort", type=float, default=0.0)
    parser.add_argument("--per-arm", action="store_true")
    parser.add_argument("--gravity-scenario", default="")
    parser.add_argument("--stop-after", type=int, default=0)
    parser.add_argument("--pause-for", type=float, default=0.0)
    parser.add_argument("--stall-at", type=int, default=0)
    parser.add_argument("--stall-for", type=float, default=0.0)
    parser.add_argument(
        "--from-bundle", action="store_true", help="read /sim/sensors instead of /joint_states"
    )
    args = parser.parse_args()
    arms = [(a.split(":")[0], int(a.split(":")[1])) for a in args.arms.split(",")]
    models = []
    weight_share = np.zeros(6)
    if args.gravity_scenario:
        from mic_controller import factory  # noqa: PLC0415
        from mic_controller.scenario import load_scenario  # noqa: PLC0415

        scenario = load_scenario(args.gravity_scenario)
        models = [factory.arm_model(a, scenario.physics.gravity) for a in scenario.arms]
        # Each arm also carries its share of the object's weight: tau += J^T (share up).
        weight_share[:3] = -scenario.object.mass * scenario.physics.gravity / len(models)

    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    node = rclpy.create_node("echo_controller")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    stamped = node.create_publisher(EffortCommand, topics.EFFORT_COMMAND, qos)
    per_arm = {
        name: node.create_publisher(Float64MultiArray, topics.effort_commands(name), qos)
        for name, _ in arms
    }
    answered: dict[str, float] = {"ticks": 0, "paused_at": 0.0}

    def on_joints(msg: JointState) -> None:
        if args.stop_after and answered["ticks"] >= args.stop_after:
            now = time.monotonic()
            if not answered["paused_at"]:
                answered["paused_at"] = now
            if not args.pause_for or now - answered["paused_at"] < args.pause_for:
                return
        if args.stall_at and answered["ticks"] == args.stall_at:
            time.sleep(args.stall_for)
        answered["ticks"] += 1
        efforts = []
        offset = 0
        for i, (_, n) in enumerate(arms):
            q = np.asarray(msg.position[offset : offset + n])
            offset += n
            if models:
                terms = models[i].compute(q, np.zeros(n))
                efforts.append(models[i].gravity_torque(q) + terms.jacobian.T @ weight_share)
            else:
                efforts.append(np.full(n, args.effort))
        if args.per_arm:
            for (name, _), effort in zip(arms, efforts, strict=True):
                per_arm[name].publish(Float64MultiArray(data=effort.tolist()))
        else:
            cmd = EffortCommand()
            cmd.header.stamp = msg.header.stamp
            cmd.joint_names = list(msg.name)
            cmd.effort = np.concatenate(efforts).tolist()
            stamped.publish(cmd)

    if args.from_bundle:

        def on_bundle(msg: SimSensors) -> None:
            on_joints(msg.joint_states)

        node.create_subscription(SimSensors, topics.SIM_SENSORS, on_bundle, qos)
    else:
        node.create_subscription(JointState, topics.JOINT_STATES, on_joints, qos)
    while not stop["now"]:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
