"""sim_node: the PyBullet bridge. Simulates the arms, the object and the obstacle of a scenario,
takes joint efforts and publishes the sensors.

    ros2 run mic_sim_bridge sim_node --ros-args -p scenario:=paper_1dof [-p mode:=realtime]

Topics (see mic_controller.topics for the full contract):
  publishes  /sim/sensors (/joint_states, the wrist wrenches, /object/odom and
             /sim/contact_wrench in one message, first in each tick), /clock (every
             ``clock_period_ticks``), /joint_states, /<arm>/ft_sensor/wrench, /object/odom,
             /sim/contact_wrench, /sim/status
  takes      /<arm>/effort_controller/commands (Float64MultiArray, the arm's joint order),
             /mic/effort_command (mic_msgs/EffortCommand, stamped: used by lockstep)

QoS: every topic is reliable with a keep-last depth of 100 (lockstep must lose nothing, and a
slow subscriber such as the recorder gets 100 ms of history to catch up from), volatile
durability. (A depth of 1000 on what the bridge publishes cost 11-14 MB of resident memory in
each of sim_node and mic_record, and real time went 3.5-5.1 -> 8.7-11.1 % late ticks in 60 s
runs.) /clock is reliable too, which rclpy's best-effort /clock subscription accepts.
/sim/status is transient local with a depth of 10: a subscriber that joins late (mic_run's,
after a short run) gets the last statuses.

Modes:
  lockstep  After publishing tick k's sensors the bridge waits for the commands that answer
            them (an EffortCommand stamped with tick k's time, or one Float64MultiArray per arm
            received after the sensors went out), then steps. Runs are deterministic and as fast
            as the loop allows. Before the first command the world waits (and re-publishes).
  realtime  Steps on the wall clock at the control rate with the latest commands held, and
            measures its tick jitter. A tick that starts late first takes every command
            already received. With ``start_after_command`` (mic_run sets it) the wall clock
            starts at the first command, tick 0 re-sent meanwhile.
Both measure the sensor-to-command time (first sensor message out to the bridge taking the
answering command; tick 0 not counted) and, with ``timing_report``, write it and the real-time factor to a JSON file at the end.
In both, when commands stop for longer than the watchdog's ``command_timeout_s`` (wall clock;
in lockstep its ``lockstep_timeout_s``, 2 s by default: there the world waits, and a stall
of the machine must not change a deterministic run) the arms are held (joint damping, or
gravity compensation plus damping) and a warning says so; control resumes when commands
return.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import rclpy.utilities
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from mic_controller import topics
from mic_controller.core.spatial import quaternion_from_rotation
from mic_controller.ros_runtime import (
    StartupError,
    declare_checked,
    freeze_startup_objects,
    init_ros,
    make_executor,
    shutdown,
    subscriber_listens,
)
from mic_controller.scenario import Scenario, ScenarioError, load_scenario
from mic_controller.wire import WireImage, raw_input_callback
from mic_msgs.msg import EffortCommand, SimSensors, SimStatus
from mic_sim_bridge.commands import CommandBook, CommandRejected, Watchdog
from mic_sim_bridge.plants import Measurement, PlantError, make_plant
from mic_sim_bridge.sensors import SensorNoise
from mic_sim_bridge.timing import DurationHistogram, TickTiming

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
# /sim/status also keeps its last samples for a subscriber that joins late (transient local):
# mic_run's subscription can match only after a short run is over, and must still see it end.
STATUS_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
# Before the first command (lockstep; real time with start_after_command): re-send tick 0 this
# often.
REPUBLISH_PERIOD_S = 0.5
START_PATIENCE_S = 5.0  # start_after_subscriber, start_after_command: warn once after this long
# wait:=poll: how often the executor is spun for what is not a command (status, parameters).
POLL_SPIN_PERIOD_S = 0.002
SENT_TICKS = 256  # ticks whose send time is kept, for the sensor-to-command time of late answers


def _stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


class SimNode(Node):
    """The bridge node. Its loop is driven by :meth:`run`, not by timers, so that lockstep can
    wait for commands and real-time can hold its period."""

    def __init__(self) -> None:
        super().__init__("sim_node")
        name = self._param("scenario", "", "scenario name (config/scenarios) or YAML path")
        mode = self._param("mode", "lockstep", "lockstep | realtime")
        timeout = self._param(
            "command_timeout_s", -1.0, "watchdog timeout [s, wall]; <= 0: the scenario's"
        )
        lockstep_timeout = self._param(
            "lockstep_timeout_s",
            -1.0,
            "watchdog timeout in lockstep [s, wall]; <= 0: the scenario's",
        )
        hold = self._param("watchdog_hold", "", "damping | gravity; empty: the scenario's")
        self.status_period = self._param(
            "status_period_ticks", 100, "ticks between /sim/status messages", minimum=1
        )
        self.clock_period = self._param(
            "clock_period_ticks",
            1,
            "ticks between /clock messages (1: every tick; lockstep controllers go by the "
            "sensor stamps and need fewer)",
            minimum=1,
        )
        self.max_ticks = self._param(
            "max_ticks", 0, "stop after this many ticks (0: the scenario's duration)", minimum=0
        )
        self.wait = self._param(
            "wait",
            "sleep",
            "how the bridge waits for commands and for the next real-time tick: sleep (blocks "
            "in the executor) or poll (takes the commands as they come, busy, and spins the "
            "executor for everything else every 2 ms: it keeps one core busy and warm; on this "
            "suite's 2-core VM an idle core makes the next tick's work ~1.5x slower)",
        )
        self.executor_kind = self._param(
            "executor", "", "events | single; empty: events (wait:=sleep), single (wait:=poll)"
        )
        self.start_after_subscriber = self._param(
            "start_after_subscriber",
            "",
            "the first sensors wait until the node of this name (e.g. mic_record) subscribes "
            "to /joint_states, the wrist wrenches, /object/odom and /sim/contact_wrench, and "
            "each of those publishers has matched it: no tick goes by unrecorded, in real time "
            "nor in lockstep (where the controller answers only what it was sent); empty: at once",
        )
        self.start_after_command = self._param(
            "start_after_command",
            False,
            "real time: the wall clock starts once a command has come (tick 0's sensors and "
            "/clock re-sent meanwhile, as lockstep always does), so that a controller still "
            "starting up does not leave the first seconds to the watchdog; false: at once",
        )
        self.separate_after_command = self._param(
            "separate_after_command",
            False,
            "lockstep: send the separate sensor topics and /clock of a tick once its command "
            "has come (or the watchdog stepped), not right after /sim/sensors: for a controller "
            "that reads /sim/sensors alone, their delivery to the recorder then falls outside "
            "the controller's compute. A controller on the separate topics would wait for them: "
            "leave it false for one",
        )
        if self.wait not in ("sleep", "poll"):
            raise StartupError(
                f"sim_node: parameter 'wait' must be sleep or poll, got {self.wait!r}"
            )
        self.polling = self.wait == "poll"
        if not self.executor_kind:
            self.executor_kind = "single" if self.polling else "events"
        if self.polling and self.executor_kind == "events":
            raise StartupError(
                "sim_node: wait:=poll needs executor:=single (the events executor queues an "
                "event for every message that polling takes past it)"
            )
        self.timing_report_path = self._param(
            "timing_report",
            "",
            "write the run's timing to this JSON file at the end: sensor-to-command time "
            "(both modes), tick jitter percentiles and histogram (real-time mode)",
        )
        if self.executor_kind not in ("events", "single"):
            raise StartupError(
                f"sim_node: parameter 'executor' must be events or single, got {self.executor_kind!r}"
            )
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
        if float(lockstep_timeout) > 0.0:
            watchdog = replace(watchdog, lockstep_timeout_s=float(lockstep_timeout))
        if hold:
            watchdog = replace(watchdog, hold=str(hold))
        self.scenario: Scenario = replace(scenario, watchdog=watchdog)
        try:
            self.plant = make_plant(self.scenario)
        except PlantError as exc:
            raise StartupError(f"sim_node: scenario {scenario.name}: {exc}") from None
        self.mode = str(mode)
        # The parameter acts in lockstep only: in real time the separate topics go out with
        # /sim/sensors whatever it says.
        self.separate_after_command = self.separate_after_command and self.mode == "lockstep"
        self.noise = SensorNoise(self.scenario.sensors)
        self.period_ns = round(1e9 / self.scenario.physics.control_rate_hz)
        self.tick = 0
        self.watchdog = Watchdog(watchdog.timeout_s(lockstep=self.mode == "lockstep"))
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
        self.pub_sensors = self.create_publisher(SimSensors, topics.SIM_SENSORS, QOS)
        self.pub_joints = self.create_publisher(JointState, topics.JOINT_STATES, QOS)
        self.pub_wrench = [
            self.create_publisher(WrenchStamped, topics.ft_wrench(a.name), QOS)
            for a in self.scenario.arms
        ]
        self.pub_odom = self.create_publisher(Odometry, topics.OBJECT_ODOM, QOS)
        self.pub_contact = self.create_publisher(WrenchStamped, topics.CONTACT_WRENCH, QOS)
        self.pub_status = self.create_publisher(SimStatus, topics.SIM_STATUS, STATUS_QOS)
        # The command subscriptions, which wait:=poll takes from directly (see take_commands).
        self._command_subscriptions: list[Subscription] = [
            self.create_subscription(
                Float64MultiArray,
                topics.effort_commands(arm.name),
                self._arm_callback(arm.name),
                QOS,
            )
            for arm in self.scenario.arms
        ]
        self._spun_wall = 0.0
        stamped = self.create_subscription(
            EffortCommand,
            topics.EFFORT_COMMAND,
            raw_input_callback(
                EffortCommand,
                self._on_effort_command,
                self._on_effort_command_image,
                self._on_undecodable_command,
            ),
            QOS,
            raw=True,
        )
        self._command_subscriptions.append(stamped)

        self._last_error_wall: dict[str, float] = {}
        self._sensor_tick = -1
        self._separate_sent_tick = -1
        self._sensors = SensorImages(self.joint_names, [a.name for a in self.scenario.arms])
        self._sensor_publishers = [  # in SensorImages.images order, /clock (the second) apart
            self.pub_sensors,
            self.pub_joints,
            *self.pub_wrench,
            self.pub_odom,
            self.pub_contact,
        ]
        self._bundle_bytes = b""
        self._sensor_bytes: list[bytes] = []  # /clock and the separate topics
        self._separate_pending: Measurement | None = None  # their values, not yet written
        self._command_names: list[str] = []  # of the last good command
        self._stamped_seen = False
        self._published_wall = 0.0
        # Sensor-to-command time, at the bridge: from the first sensor message of a tick
        # leaving to the bridge taking the last command that answers it [s, wall]; tick 0
        # (which waits for the controller to start) is not counted.
        self.sensor_to_command = DurationHistogram()
        # When the sensors of the last SENT_TICKS ticks started to go out [s, perf_counter], by
        # tick % SENT_TICKS (real time answers a tick after the bridge has gone on).
        self._sent_tick = np.full(SENT_TICKS, -1, dtype=np.int64)
        self._sent_at = np.zeros(SENT_TICKS)
        self._answered_tick = -1  # the newest tick whose answer was counted
        self.commands_seen = 0  # command messages taken off the wire (real time drains them)
        # When the loop began: lockstep's first answer, real time's first tick [s, monotonic].
        self.first_step_wall = -1.0
        self._periods: list[float] = []
        self._late = 0
        self.tick_timing = TickTiming(self.period_ns * 1e-9)  # real-time mode: the tick starts
        self._step_times: list[float] = []
        self.get_logger().info(
            f"scenario {self.scenario.name} ({self.scenario.description}); mode {self.mode}; "
            f"{len(self.scenario.arms)} arm(s); {self.scenario.physics.control_rate_hz:g} Hz x "
            f"{self.scenario.physics.substeps} substeps; watchdog {self.watchdog.timeout_s:g} s -> {watchdog.hold} hold"
        )

    def _param(self, name: str, default: Any, description: str, minimum: int | None = None) -> Any:
        return declare_checked(self, name, default, description, minimum)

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
            self.commands_seen += 1
            try:
                warning = self.commands.take_arm(arm, msg.data, time.monotonic())
            except CommandRejected as exc:
                self._throttled(exc.cause, str(exc))
                return
            if warning:
                self._throttled("clipped", warning, rejected=False)

        return callback

    # /mic/effort_command on a raw subscription (raw_input_callback): a command with the joint
    # names (and count) of the last accepted one is read in place, any other is deserialized
    # first; the checks are the same.
    def _on_effort_command(self, msg: EffortCommand) -> bool:
        self.commands_seen += 1
        if not msg.joint_names:
            self.commands.rejected += 1
            self._throttled("empty", "effort command names no joints")
            return False
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        names = list(msg.joint_names)
        if not self._take_command(names, msg.effort, stamp_ns):
            return False
        self._command_names = names  # those of the layout read in place from now on
        return True

    def _on_effort_command_image(self, image: WireImage) -> None:
        self.commands_seen += 1
        self._take_command(
            self._command_names, image.field("effort").copy(), image.stamp().get_ns()
        )

    def _on_undecodable_command(self, exc: Exception) -> None:
        self.commands_seen += 1
        self.commands.rejected += 1
        self._throttled("undecodable", f"undecodable effort command ({type(exc).__name__})")

    def _take_command(self, names: list[str], effort: Any, stamp_ns: int) -> bool:
        try:
            warning = self.commands.take_stamped(names, effort, time.monotonic(), stamp_ns)
        except CommandRejected as exc:
            self._throttled(exc.cause, str(exc))
            return False
        self._stamped_seen = True  # a good stamped command: lockstep follows the stamps from now on
        tick, slot = stamp_ns // self.period_ns, (stamp_ns // self.period_ns) % SENT_TICKS
        if (
            tick > max(self._answered_tick, 0)  # tick 0 is the start-up handshake: not counted
            and self._sent_tick[slot] == tick
            and stamp_ns == tick * self.period_ns
            and self.commands.complete_for(stamp_ns)
        ):
            self._answered_tick = tick
            self.sensor_to_command.add(time.perf_counter() - float(self._sent_at[slot]))
        if warning:
            self._throttled("clipped", warning, rejected=False)
        return True

    # ----------------------------------------------------------------- waiting
    def wait_once(self, executor: Any, timeout_s: float) -> None:
        """Handle what arrives: with wait:=sleep, whatever comes within ``timeout_s`` [s, wall]
        (one executor spin); with wait:=poll, the commands waiting now, without blocking (the
        core yielded to any other runnable thread when there are none), and the executor's
        other work (status, parameters) once every POLL_SPIN_PERIOD_S. Until the first command
        has come, wait:=poll sleeps too: the processes still starting up (the controller, the
        recorder) get both cores."""
        if not self.polling or self.commands_seen == 0:
            executor.spin_once(timeout_sec=timeout_s)
            return
        if not self.take_commands():
            os.sched_yield()  # nothing yet: let this core's other threads run (DDS delivery)
        now = time.monotonic()
        if now - self._spun_wall >= POLL_SPIN_PERIOD_S:
            self._spun_wall = now
            executor.spin_once(timeout_sec=0.0)

    def take_commands(self) -> int:
        """Take every message waiting on the command subscriptions, as an executor does
        (``take_message`` on the subscription's handle), and hand each to its callback; how
        many were taken."""
        taken = 0
        for subscription in self._command_subscriptions:
            while True:
                with subscription.handle:
                    message = subscription.handle.take_message(
                        subscription.msg_type, subscription.raw
                    )
                if message is None:
                    break
                subscription.callback(message[0])
                taken += 1
        return taken

    # ----------------------------------------------------------------- sensors
    def now_ns(self) -> int:
        return self.tick * self.period_ns

    def publish_sensors(self) -> None:
        """Publish this tick's sensors. A re-publication of the same tick (lockstep, before the
        first command) sends the very same bytes: the noise is drawn once per tick."""
        if self._sensor_tick != self.tick:
            measurement = self.noise.apply(self.plant.measure())
            self._bundle_bytes = self._sensors.fill(self.now_ns(), measurement)
            self._separate_pending = measurement
            self._sensor_tick = self.tick
        # /sim/sensors first: a lockstep controller waits for it alone, and the separate
        # topics are written and go out while it computes.
        slot = self.tick % SENT_TICKS
        if self._sent_tick[slot] != self.tick:  # a re-sent tick counts from its first sending
            self._sent_tick[slot], self._sent_at[slot] = self.tick, time.perf_counter()
        self.pub_sensors.publish(self._bundle_bytes)
        self._published_wall = time.monotonic()
        # Tick 0 (the start-up handshake, re-sent until a controller answers) goes out whole:
        # what joins late sees every topic.
        if not self.separate_after_command or self.tick == 0:
            self.publish_separate(again=True)

    def publish_separate(self, again: bool = False) -> None:
        """Publish this tick's separate sensor topics (and /clock when due), unless they have
        gone out already and not ``again`` (a re-publication of the tick sends them again)."""
        if self._separate_pending is not None:
            self._sensor_bytes = self._sensors.fill_separate(self.now_ns(), self._separate_pending)
            self._separate_pending = None
        elif not again and self._separate_sent_tick == self.tick:
            return
        self._separate_sent_tick = self.tick
        clock, *separate = self._sensor_bytes
        if self.tick % self.clock_period == 0:
            self.pub_clock.publish(clock)
        for publisher, data in zip(self._sensor_publishers[1:], separate, strict=True):
            publisher.publish(data)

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
        latency = self.sensor_to_command
        if latency.count:
            msg.sensor_to_command_count = latency.count
            msg.sensor_to_command_median_s = latency.percentile(50) or 0.0
            msg.sensor_to_command_p99_s = latency.percentile(99) or 0.0
            msg.sensor_to_command_max_s = latency.max_s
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
                f"watchdog: no commands for {self.watchdog.timeout_s:g} s: holding the arms ({w.hold} hold)"
            )
        elif change == "released":
            self.get_logger().info("watchdog: commands are back: control resumed")

    @property
    def finished(self) -> bool:
        limit = self.max_ticks or round(
            self.scenario.duration_s * self.scenario.physics.control_rate_hz
        )
        return self.tick >= limit


class _SensorViews:
    """The views of one tick's sensor values in serialized messages: a JointState, one
    WrenchStamped per arm, an Odometry and a WrenchStamped, at ``prefix[part]`` in their image
    (empty prefixes: each part is a message of its own)."""

    def __init__(
        self,
        joints: WireImage,
        wrenches: list[WireImage],
        odom: WireImage,
        contact: WireImage,
        prefix: dict[str, str],
    ) -> None:
        j, w, o, c = (prefix.get(k, "") for k in ("joints", "wrenches", "odom", "contact"))
        self.stamps = [
            joints.stamp(f"{j}header.stamp"),
            odom.stamp(f"{o}header.stamp"),
            contact.stamp(f"{c}header.stamp"),
        ]
        self.q, self.qdot, self.effort = (
            joints.field(f"{j}{f}") for f in ("position", "velocity", "effort")
        )
        self.wrenches = []
        for i, image in enumerate(wrenches):
            at = w.format(i)
            self.stamps.append(image.stamp(f"{at}header.stamp"))
            self.wrenches.append(image.wrench(f"{at}wrench"))
        self.pose = odom.pose(f"{o}pose.pose")
        self.twist = odom.twist(f"{o}twist.twist")
        self.contact = contact.wrench(f"{c}wrench")


class SensorImages:
    """The sensor messages of a tick, kept serialized (:mod:`mic_controller.wire`): each tick
    writes the measurement into their fields and publishes their bytes, in this order:
    /sim/sensors (all of them in one), /clock, /joint_states, the wrist wrenches (arm order),
    /object/odom, /sim/contact_wrench."""

    def __init__(self, joint_names: list[str], arm_names: list[str]) -> None:
        n, arms = len(joint_names), len(arm_names)
        # The object's quaternion and body-frame twist of the tick fill() wrote.
        self._quaternion = np.array([0.0, 0.0, 0.0, 1.0])
        self._body_twist = np.zeros(6)
        self.clock = WireImage(Clock())
        js = JointState(name=joint_names, position=[0.0] * n, velocity=[0.0] * n, effort=[0.0] * n)
        world = Header(frame_id=topics.WORLD_FRAME)
        odom = Odometry(header=world, child_frame_id=topics.OBJECT_FRAME)
        self.joints = WireImage(js)
        self.wrenches = [WireImage(WrenchStamped(header=world)) for _ in range(arms)]
        self.odom = WireImage(odom)
        self.contact = WireImage(WrenchStamped(header=world))
        self.bundle = WireImage(
            SimSensors(
                joint_states=js,
                arm_names=arm_names,
                wrist_wrenches=[WrenchStamped(header=world) for _ in range(arms)],
                object_odom=odom,
                contact_wrench=WrenchStamped(header=world),
            )
        )
        b = self.bundle
        self.images = [b, self.clock, self.joints, *self.wrenches, self.odom, self.contact]
        self._clock = self.clock.stamp("clock")
        self._views = [
            _SensorViews(self.joints, self.wrenches, self.odom, self.contact, {}),
            _SensorViews(
                b,
                [b] * arms,
                b,
                b,
                {
                    "joints": "joint_states.",
                    "wrenches": "wrist_wrenches[{}].",
                    "odom": "object_odom.",
                    "contact": "contact_wrench.",
                },
            ),
        ]

    def fill(self, stamp_ns: int, m: Measurement) -> bytes:
        """Write measurement ``m`` at sim time ``stamp_ns`` into /sim/sensors; its bytes. The
        other messages follow with :meth:`fill_separate` (after /sim/sensors went out)."""
        self._quaternion = quaternion_from_rotation(m.object_rotation)
        # ROS: the twist is in child_frame_id, the object's body frame.
        R_T = m.object_rotation.T
        self._body_twist = np.concatenate([R_T @ m.object_twist[:3], R_T @ m.object_twist[3:]])
        self._write(self._views[1], stamp_ns, m)
        return self.bundle.tobytes()

    def fill_separate(self, stamp_ns: int, m: Measurement) -> list[bytes]:
        """The same measurement into /clock and the separate topics (after :meth:`fill`); their
        bytes, in ``images`` order."""
        self._clock.set_ns(stamp_ns)
        self._write(self._views[0], stamp_ns, m)
        return [im.tobytes() for im in self.images[1:]]

    def _write(self, v: _SensorViews, stamp_ns: int, m: Measurement) -> None:
        for stamp in v.stamps:
            stamp.set_ns(stamp_ns)
        offset = 0
        for arm, wrench in zip(m.arms, v.wrenches, strict=True):
            k = len(arm.q)
            v.q[offset : offset + k] = arm.q
            v.qdot[offset : offset + k] = arm.qdot
            v.effort[offset : offset + k] = arm.effort
            offset += k
            wrench[:] = arm.wrench_on_object
        v.pose[:3] = m.object_position
        v.pose[3:] = self._quaternion
        v.twist[:] = self._body_twist
        v.contact[:] = m.contact_wrench


def wait_for_start_subscriber(node: SimNode, executor: Any, stop: Any) -> None:
    """With ``start_after_subscriber``, until that node subscribes to the sensor topics (and
    each publisher has matched it): no sensor message goes out before, so a recorder started
    beside the controller misses no tick."""
    if not node.start_after_subscriber:
        return
    separate = node._sensor_publishers[1:]  # the sensor topics, /sim/sensors apart
    waiting_since = time.monotonic()
    warned = False
    while (
        not stop.requested
        and rclpy.utilities.ok()
        and not subscriber_listens(node, separate, node.start_after_subscriber)
    ):
        executor.spin_once(timeout_sec=0.05)
        if not warned and time.monotonic() - waiting_since > START_PATIENCE_S:
            warned = True
            node.get_logger().warning(
                f"not stepping yet: waiting for node '{node.start_after_subscriber}' to "
                "subscribe to the sensor topics (parameter start_after_subscriber)"
            )
    if not stop.requested:
        node.get_logger().info(
            f"{node.start_after_subscriber} subscribes to the sensor topics: stepping"
        )


def resend_tick_when_due(node: SimNode, now: float) -> bool:
    """Before the first command: publish the tick's sensors and status again once
    REPUBLISH_PERIOD_S has passed since they last went out (the controller may not have
    discovered the bridge yet). True if they went out."""
    if now - node._published_wall <= REPUBLISH_PERIOD_S:
        return False
    node.publish_sensors()
    node.publish_status()
    return True


def run_lockstep(node: SimNode, executor: Any, stop: Any) -> None:
    """Publish, wait for the answering commands (or the watchdog), step; until the duration ends."""
    wait_for_start_subscriber(node, executor, stop)
    started = False
    node.publish_sensors()
    node.publish_status()
    while not stop.requested and rclpy.utilities.ok() and not node.finished:
        sent = node._published_wall
        stamp = node.now_ns()
        while not stop.requested:
            node.wait_once(executor, 0.005)
            if node._stamped_seen and node.commands.complete_for(stamp):
                break
            if not node._stamped_seen and node.commands.all_received_since(sent):
                break
            now = time.monotonic()
            if not started and resend_tick_when_due(node, now):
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
        if answered and not started:
            started, node.first_step_wall = True, now
        node.report_watchdog(
            node.watchdog.update(now, now if answered else node.commands.newest_wall())
        )
        if node.separate_after_command:
            node.publish_separate()  # this tick's, before the world moves on
        node.step(node.commands.efforts() if answered else None)
        node.publish_sensors()
    if node.separate_after_command:
        node.publish_separate()  # the last tick's: the recording ends with it


def drain_commands(node: SimNode, executor: Any, limit: int = 64) -> None:
    """Take every command already received, before a late real-time step: without it a bridge
    that runs late never spins and acts on ever older commands (it did: 12-75 ms behind).
    (An idle ``spin_once(0)`` of this rclpy's EventsExecutor costs ~90 us: on time, the wait
    for the tick does the taking.) With wait:=poll the commands are taken directly."""
    if node.polling:
        node.take_commands()
        return
    for _ in range(limit):
        seen = node.commands_seen
        executor.spin_once(timeout_sec=0.0)
        if node.commands_seen == seen:
            return


def wait_for_first_command(node: SimNode, executor: Any, stop: Any) -> None:
    """Real time with ``start_after_command``: re-send tick 0 every REPUBLISH_PERIOD_S until a
    command comes (the controller may not have discovered the bridge yet, or still be starting
    up). It is taken: the first step applies it."""
    waiting_since = time.monotonic()
    warned = False
    while not stop.requested and rclpy.utilities.ok() and node.commands_seen == 0:
        node.wait_once(executor, 0.005)
        now = time.monotonic()
        resend_tick_when_due(node, now)
        if not warned and now - waiting_since > START_PATIENCE_S:
            warned = True
            node.get_logger().warning(
                "real time not started yet: waiting for a first command (parameter "
                "start_after_command)"
            )
    if node.commands_seen and not stop.requested:
        node.get_logger().info(
            f"first command after {time.monotonic() - waiting_since:.2f} s: real time starts"
        )


def run_realtime(node: SimNode, executor: Any, stop: Any) -> None:
    """Step on the wall clock at the control rate with the latest commands held."""
    period = node.period_ns * 1e-9
    wait_for_start_subscriber(node, executor, stop)
    node.publish_sensors()
    node.publish_status()
    if node.start_after_command:
        wait_for_first_command(node, executor, stop)
    next_tick = time.monotonic()
    last_start = None
    while not stop.requested and rclpy.utilities.ok() and not node.finished:
        next_tick += period
        waited = False
        while True:
            remaining = next_tick - time.monotonic()
            if remaining <= 0.0:
                break
            node.wait_once(executor, min(remaining, 0.002) if remaining > 2e-4 else 0.0)
            waited = True
        if not waited:  # late: no time to wait in, but what has arrived is taken
            drain_commands(node, executor)
        start = time.monotonic()
        if node.first_step_wall < 0.0:
            node.first_step_wall = start
        node.tick_timing.add_start(start)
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


def report_timing(node: SimNode) -> None:
    """Log the run's timing and write it to ``timing_report`` (JSON) if asked."""
    wall = time.monotonic() - node.first_step_wall if node.first_step_wall >= 0.0 else None
    report: dict[str, Any] = {
        "mode": node.mode,
        "ticks_stepped": node.tick,
        "wall_s": wall,  # from the first step to the end of the run
        "real_time_factor": node.now_ns() * 1e-9 / wall if wall else None,
    }
    if node.mode == "realtime":
        report.update(node.tick_timing.report(node._late))
        j = report["jitter_s"]
        if j.get("p99") is not None:
            node.get_logger().info(
                f"real-time timing: {report['ticks']} ticks, {report['ticks_late']} late "
                f"({100 * report['late_fraction']:.2f} %), tick jitter median {1e3 * j['p50']:.3f} ms, "
                f"p99 {1e3 * j['p99']:.3f} ms, max {1e3 * j['max']:.3f} ms"
            )
    latency = report["sensor_to_command_s"] = node.sensor_to_command.summary()
    if latency["count"]:
        node.get_logger().info(
            f"sensor-to-command at the bridge: {latency['count']} ticks, median "
            f"{1e3 * latency['p50']:.3f} ms, p99 {1e3 * latency['p99']:.3f} ms, "
            f"max {1e3 * latency['max']:.3f} ms"
        )
    if node.timing_report_path:
        try:
            Path(node.timing_report_path).write_text(json.dumps(report, indent=2))
        except OSError as exc:
            node.get_logger().error(f"timing_report {node.timing_report_path}: {exc}")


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
        executor = make_executor(node.executor_kind)
        executor.add_node(node)
        freeze_startup_objects()
        (run_realtime if node.mode == "realtime" else run_lockstep)(node, executor, stop)
        report_timing(node)
        if node.finished:
            node.publish_status()
            sim_s = node.now_ns() * 1e-9
            wall = time.monotonic() - node.first_step_wall if node.first_step_wall >= 0 else 0.0
            node.get_logger().info(
                f"scenario finished after {node.tick} ticks ({sim_s:.3f} s sim time"
                + (
                    f", {wall:.2f} s of wall time from the first step: {sim_s / wall:.2f}x real time)"
                    if wall > 0
                    else ")"
                )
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
