"""sim_node: the PyBullet bridge. Simulates the arms, the object and the obstacle of a scenario,
takes joint efforts and publishes the sensors.

    ros2 run mic_sim_bridge sim_node --ros-args -p scenario:=paper_1dof [-p mode:=realtime]

Topics (see mic_controller.topics for the full contract):
  publishes  /clock, /joint_states, /<arm>/ft_sensor/wrench, /object/odom,
             /sim/contact_wrench, /sim/status
  takes      /<arm>/effort_controller/commands (Float64MultiArray, the arm's joint order),
             /mic/effort_command (mic_msgs/EffortCommand, stamped: used by lockstep)

QoS: every topic is reliable with a keep-last depth of 100 (lockstep must lose nothing, and a
slow subscriber such as the recorder gets 100 ms of history to catch up from), volatile durability. /clock is reliable too, which rclpy's
best-effort /clock subscription accepts.

Modes:
  lockstep  After publishing tick k's sensors the bridge waits for the commands that answer
            them (an EffortCommand stamped with tick k's time, or one Float64MultiArray per arm
            received after the sensors went out), then steps. Runs are deterministic and as fast
            as the loop allows. Before the first command the world waits (and re-publishes).
  realtime  Steps on the wall clock at the control rate with the latest commands held, and
            measures its tick jitter.
In both, when commands stop for longer than the watchdog's ``command_timeout_s`` (wall clock)
the arms are held (joint damping, or gravity compensation plus damping) and a warning says
so; control resumes when commands return.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from typing import Any

import numpy as np
import rclpy.utilities
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from mic_controller import topics
from mic_controller.core.spatial import quaternion_from_rotation
from mic_controller.ros_runtime import StartupError, init_ros, make_executor, shutdown
from mic_controller.scenario import Scenario, ScenarioError, load_scenario
from mic_msgs.msg import EffortCommand, SimStatus
from mic_sim_bridge.commands import CommandBook, CommandRejected, Watchdog
from mic_sim_bridge.plants import Measurement, PlantError, make_plant
from mic_sim_bridge.sensors import SensorNoise

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
REPUBLISH_PERIOD_S = 0.5  # lockstep, before the first command: re-send the sensors this often


def _stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


class SimNode(Node):
    """The bridge node. Its loop is driven by :meth:`run`, not by timers, so that lockstep can
    wait for commands and real-time can hold its period."""

    def __init__(self) -> None:
        super().__init__("sim_node")
        p = self.declare_parameter(
            "scenario",
            "",
            ParameterDescriptor(description="scenario name (config/scenarios) or YAML path"),
        )
        mode = self.declare_parameter(
            "mode", "lockstep", ParameterDescriptor(description="lockstep | realtime")
        ).value
        timeout = self.declare_parameter(
            "command_timeout_s",
            -1.0,
            ParameterDescriptor(description="watchdog timeout [s, wall]; < 0: the scenario's"),
        ).value
        hold = self.declare_parameter(
            "watchdog_hold",
            "",
            ParameterDescriptor(description="damping | gravity; empty: the scenario's"),
        ).value
        self.status_period = max(
            1,
            int(
                self.declare_parameter(
                    "status_period_ticks",
                    100,
                    ParameterDescriptor(description="ticks between /sim/status messages"),
                ).value
            ),
        )
        self.max_ticks = int(
            self.declare_parameter(
                "max_ticks",
                0,
                ParameterDescriptor(
                    description="stop after this many ticks (0: the scenario's duration)"
                ),
            ).value
        )
        name = str(p.value)
        if not name:
            raise StartupError(
                "sim_node: parameter 'scenario' is required (a name such as paper_1dof, or a YAML path)"
            )
        if mode not in ("lockstep", "realtime"):
            raise StartupError(
                f"sim_node: parameter 'mode' must be lockstep or realtime, got {mode!r}"
            )
        if hold not in ("", "damping", "gravity"):
            raise StartupError(
                f"sim_node: parameter 'watchdog_hold' must be damping or gravity, got {hold!r}"
            )
        try:
            scenario = load_scenario(name)
        except ScenarioError as exc:
            raise StartupError(f"sim_node: bad scenario: {exc}") from None
        watchdog = scenario.watchdog
        if float(timeout) > 0.0:
            watchdog = replace(watchdog, command_timeout_s=float(timeout))
        if hold:
            watchdog = replace(watchdog, hold=str(hold))
        self.scenario: Scenario = replace(scenario, watchdog=watchdog)
        try:
            self.plant = make_plant(self.scenario)
        except PlantError as exc:
            raise StartupError(f"sim_node: scenario {scenario.name}: {exc}") from None
        self.mode = str(mode)
        self.noise = SensorNoise(self.scenario.sensors)
        self.period_ns = round(1e9 / self.scenario.physics.control_rate_hz)
        self.tick = 0
        self.watchdog = Watchdog(watchdog.command_timeout_s)
        limits = getattr(self.plant, "effort_limits", None)
        arms = []
        for i, arm in enumerate(self.scenario.arms):
            lim = (
                limits[i]
                if limits is not None
                else (
                    arm.effort_limits
                    if arm.effort_limits is not None
                    else np.zeros(len(arm.joints))
                )
            )
            arms.append((arm.name, [topics.joint_state_name(arm.name, j) for j in arm.joints], lim))
        self.commands = CommandBook.create(arms)
        self.joint_names = [n for _, names, _ in arms for n in names]

        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, QOS)
        self.pub_joints = self.create_publisher(JointState, topics.JOINT_STATES, QOS)
        self.pub_wrench = [
            self.create_publisher(WrenchStamped, topics.ft_wrench(a.name), QOS)
            for a in self.scenario.arms
        ]
        self.pub_odom = self.create_publisher(Odometry, topics.OBJECT_ODOM, QOS)
        self.pub_contact = self.create_publisher(WrenchStamped, topics.CONTACT_WRENCH, QOS)
        self.pub_status = self.create_publisher(SimStatus, topics.SIM_STATUS, QOS)
        for arm in self.scenario.arms:
            self.create_subscription(
                Float64MultiArray,
                topics.effort_commands(arm.name),
                self._arm_callback(arm.name),
                QOS,
            )
        self.create_subscription(EffortCommand, topics.EFFORT_COMMAND, self._on_effort_command, QOS)

        self._last_error_wall: dict[str, float] = {}
        self._sensor_tick = -1
        self._sensor_messages: list[tuple[Any, Any]] = []
        self._stamped_seen = False
        self._published_wall = 0.0
        self._periods: list[float] = []
        self._late = 0
        self._step_times: list[float] = []
        self.get_logger().info(
            f"scenario {self.scenario.name} ({self.scenario.description}); mode {self.mode}; "
            f"{len(self.scenario.arms)} arm(s); {self.scenario.physics.control_rate_hz:g} Hz x "
            f"{self.scenario.physics.substeps} substeps; watchdog {watchdog.command_timeout_s:g} s -> {watchdog.hold} hold"
        )

    # ----------------------------------------------------------------- commands
    def _throttled(self, cause: str, message: str, rejected: bool = True) -> None:
        """Log at most once a second per cause: an error for a rejected command, else a warning."""
        now = time.monotonic()
        if now - self._last_error_wall.get(cause, -1e9) < 1.0:
            return
        self._last_error_wall[cause] = now
        if rejected:
            self.get_logger().error(
                f"command rejected ({cause}): {message}; holding the last good command"
            )
        else:
            self.get_logger().warning(message)

    def _arm_callback(self, arm: str) -> Any:
        def callback(msg: Float64MultiArray) -> None:
            try:
                warning = self.commands.take_arm(arm, msg.data, time.monotonic())
            except CommandRejected as exc:
                self._throttled(exc.cause, str(exc))
                return
            if warning:
                self._throttled("clipped", warning, rejected=False)

        return callback

    def _on_effort_command(self, msg: EffortCommand) -> None:
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        try:
            if not msg.joint_names:
                self.commands.rejected += 1
                raise CommandRejected("empty", "effort command names no joints")
            warning = self.commands.take_stamped(
                msg.joint_names, msg.effort, time.monotonic(), stamp_ns
            )
        except CommandRejected as exc:
            self._throttled(exc.cause, str(exc))
            return
        self._stamped_seen = True  # a good stamped command: lockstep follows the stamps from now on
        if warning:
            self._throttled("clipped", warning, rejected=False)

    # ----------------------------------------------------------------- sensors
    def now_ns(self) -> int:
        return self.tick * self.period_ns

    def publish_sensors(self) -> None:
        """Publish this tick's sensors. A re-publication of the same tick (lockstep, before the
        first command) sends the very same messages: the noise is drawn once per tick."""
        if self._sensor_tick != self.tick:
            self._sensor_messages_for_tick()
            self._sensor_tick = self.tick
        for publisher, message in self._sensor_messages:
            publisher.publish(message)
        self._published_wall = time.monotonic()

    def _make_sensor_messages(self) -> list[tuple[Any, Any]]:
        """The tick's messages, built once and refilled in place every tick (building ROS
        messages from scratch is a large part of a Python node's per-tick cost)."""
        js = JointState(name=self.joint_names)
        odom = Odometry()
        odom.header.frame_id = topics.WORLD_FRAME
        odom.child_frame_id = topics.OBJECT_FRAME
        wrenches = [WrenchStamped() for _ in self.pub_wrench]
        contact = WrenchStamped()
        for w in (*wrenches, contact):
            w.header.frame_id = topics.WORLD_FRAME
        return [
            (self.pub_clock, Clock()),
            (self.pub_joints, js),
            *zip(self.pub_wrench, wrenches, strict=True),
            (self.pub_odom, odom),
            (self.pub_contact, contact),
        ]

    def _sensor_messages_for_tick(self) -> list[tuple[Any, Any]]:
        if not self._sensor_messages:
            self._sensor_messages = self._make_sensor_messages()
        stamp = _stamp(self.now_ns())
        m: Measurement = self.noise.apply(self.plant.measure())
        messages = self._sensor_messages
        n = len(self.pub_wrench)
        clock, js = messages[0][1], messages[1][1]
        odom, contact = messages[2 + n][1], messages[3 + n][1]
        clock.clock = stamp
        js.header.stamp = stamp
        js.position = np.concatenate([a.q for a in m.arms]).tolist()
        js.velocity = np.concatenate([a.qdot for a in m.arms]).tolist()
        js.effort = np.concatenate([a.effort for a in m.arms]).tolist()
        for (_, msg), arm in zip(messages[2 : 2 + n], m.arms, strict=True):
            _fill_wrench(msg, stamp, arm.wrench_on_object)
        odom.header.stamp = stamp
        pose = odom.pose.pose
        pose.position.x, pose.position.y, pose.position.z = m.object_position.tolist()
        o = pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_rotation(m.object_rotation).tolist()
        t = odom.twist.twist  # ROS: the twist is in child_frame_id, the object's body frame
        t.linear.x, t.linear.y, t.linear.z = (m.object_rotation.T @ m.object_twist[:3]).tolist()
        t.angular.x, t.angular.y, t.angular.z = (m.object_rotation.T @ m.object_twist[3:]).tolist()
        _fill_wrench(contact, stamp, m.contact_wrench)
        return messages

    def publish_status(self) -> None:
        msg = SimStatus()
        msg.header.stamp = _stamp(self.now_ns())
        msg.tick = self.tick
        msg.mode = self.mode
        msg.scenario = self.scenario.name
        msg.watchdog_active = self.watchdog.active
        msg.watchdog_hold = self.scenario.watchdog.hold
        msg.watchdog_engagements = self.watchdog.engagements
        msg.commands_accepted = self.commands.accepted
        msg.commands_clipped = self.commands.clipped
        msg.commands_rejected = self.commands.rejected
        nominal = self.period_ns * 1e-9
        if self._periods:
            periods = np.asarray(self._periods)
            msg.tick_period_mean_s = float(periods.mean())
            msg.tick_jitter_max_s = float(np.abs(periods - nominal).max())
        msg.ticks_late = self._late
        if self._step_times:
            msg.step_wall_time_mean_s = float(np.mean(self._step_times))
        self._periods.clear()
        self._step_times.clear()
        self.pub_status.publish(msg)

    # ----------------------------------------------------------------- stepping
    def step(self, efforts: list[np.ndarray] | None) -> None:
        """One control period with ``efforts``, or with the watchdog's hold when None."""
        start = time.perf_counter()
        if efforts is None:
            w = self.scenario.watchdog
            self.plant.step(self.commands.efforts(), hold=(w.hold, w.hold_damping))
        else:
            self.plant.step(efforts)
        self._step_times.append(time.perf_counter() - start)
        self.tick += 1
        if self.tick % self.status_period == 0:
            self.publish_status()

    def report_watchdog(self, change: str | None) -> None:
        if change == "engaged":
            w = self.scenario.watchdog
            self.get_logger().warning(
                f"watchdog: no commands for {w.command_timeout_s:g} s: holding the arms ({w.hold} hold)"
            )
        elif change == "released":
            self.get_logger().info("watchdog: commands are back: control resumed")

    @property
    def finished(self) -> bool:
        limit = self.max_ticks or round(
            self.scenario.duration_s * self.scenario.physics.control_rate_hz
        )
        return self.tick >= limit


def _fill_wrench(msg: WrenchStamped, stamp: Time, w: np.ndarray) -> None:
    msg.header.stamp = stamp
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, m.x, m.y, m.z = w.tolist()


def run_lockstep(node: SimNode, executor: Any, stop: Any) -> None:
    """Publish, wait for the answering commands (or the watchdog), step; until the duration ends."""
    started = False
    node.publish_sensors()
    node.publish_status()
    while not stop.requested and rclpy.utilities.ok() and not node.finished:
        sent = node._published_wall
        stamp = node.now_ns()
        while not stop.requested:
            executor.spin_once(timeout_sec=0.005)
            if node._stamped_seen and node.commands.complete_for(stamp):
                break
            if not node._stamped_seen and node.commands.all_received_since(sent):
                break
            now = time.monotonic()
            if not started and now - node._published_wall > REPUBLISH_PERIOD_S:
                node.publish_sensors()  # the controller may not have discovered us yet
                node.publish_status()
                sent = min(sent, node._published_wall)
            # Commands overdue: the watchdog takes over; while it holds, step at the control rate.
            patience = node.period_ns * 1e-9 if node.watchdog.active else node.watchdog.timeout_s
            if started and now - sent > patience:
                break
        if stop.requested:
            break
        now = time.monotonic()
        answered = (node._stamped_seen and node.commands.complete_for(stamp)) or (
            not node._stamped_seen and node.commands.all_received_since(sent)
        )
        started = started or answered
        node.report_watchdog(
            node.watchdog.update(now, now if answered else node.commands.newest_wall())
        )
        node.step(node.commands.efforts() if answered else None)
        node.publish_sensors()


def run_realtime(node: SimNode, executor: Any, stop: Any) -> None:
    """Step on the wall clock at the control rate with the latest commands held."""
    period = node.period_ns * 1e-9
    next_tick = time.monotonic()
    last_start = None
    node.publish_sensors()
    node.publish_status()
    while not stop.requested and rclpy.utilities.ok() and not node.finished:
        next_tick += period
        while True:
            remaining = next_tick - time.monotonic()
            if remaining <= 0.0:
                break
            executor.spin_once(timeout_sec=min(remaining, 0.002) if remaining > 2e-4 else 0.0)
        start = time.monotonic()
        if last_start is not None:
            node._periods.append(start - last_start)
            if start - next_tick > period:
                node._late += 1
        last_start = start
        if start - next_tick > 10 * period:  # fell far behind (suspended?): do not try to catch up
            next_tick = start
        newest = node.commands.newest_wall()
        node.report_watchdog(node.watchdog.update(start, newest))
        node.step(None if node.watchdog.active else node.commands.efforts())
        node.publish_sensors()


def main(args: list[str] | None = None) -> int:
    stop = init_ros(args if args is not None else sys.argv)
    node: SimNode | None = None
    executor = None
    try:
        try:
            node = SimNode()
        except StartupError as exc:
            print(str(exc), file=sys.stderr)
            return 2
        executor = make_executor(str(node.declare_parameter("executor", "events").value))
        executor.add_node(node)
        (run_realtime if node.mode == "realtime" else run_lockstep)(node, executor, stop)
        if node.finished:
            node.publish_status()
            node.get_logger().info(
                f"scenario finished after {node.tick} ticks ({node.now_ns() * 1e-9:.3f} s sim time)"
            )
            # keep serving until told to stop, so subscribers get the last messages
            while not stop.requested and rclpy.utilities.ok():
                executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.plant.close()
        shutdown(executor, node)
    return 0


if __name__ == "__main__":
    sys.exit(main())
