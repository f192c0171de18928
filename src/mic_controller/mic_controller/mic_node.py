"""mic_node: the cooperative-manipulation controller (MIC, OIC or per-arm impedance) on topics.

    ros2 run mic_controller mic_node --ros-args -p scenario:=paper_1dof [-p law:=oic]
    ros2 run mic_controller mic_node --ros-args --params-file config/controller/mic_node.yaml

The scenario file is the source of truth for the arm models, the object, the grasps, the
trajectory and the default gains; parameters override the law, estimator, gains and timing.

Each tick: the latest /joint_states, /<arm>/ft_sensor/wrench, /object/odom (and
/sim/contact_wrench when the estimator is ``exact``) -> the core -> joint efforts on
/<arm>/effort_controller/commands and /mic/effort_command (stamped with the sensor time it
answers), diagnostics on /mic/state. With ``tick_source: sensors`` a tick runs as soon as every
required topic has delivered the sample of a new time stamp (lockstep with the simulator);
with ``tick_source: timer`` a timer at ``control_rate_hz`` uses the newest samples (the first
tick, before the sensor clock has moved, runs on the first complete sample). With
``sensor_input: sim_sensors`` those sensor values come from the simulation bridge's
/sim/sensors instead, one message per tick with the same contracts and the same checks.

Safety: an input with NaN/Inf, wrong lengths, unknown joint names or a zero quaternion is
refused and counted; the law never runs on data older than ``sensor_timeout_s`` (sensor time)
-- then gravity compensation of the arms is sent instead and a warning names the topic; if
/joint_states itself stops for ``sensor_timeout_wall_s`` of wall time, nothing is sent (the
bridge's watchdog holds the arms) until it returns. A non-finite effort never leaves the node.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3, Wrench, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from mic_controller import factory, topics
from mic_controller.core.impedance import ImpedanceGains
from mic_controller.core.laws import (
    ArmState,
    ControllerInput,
    ControlOutput,
    CooperativeController,
    NonFiniteEffortError,
    ObjectState,
)
from mic_controller.core.spatial import quaternion_from_rotation, rotation_from_quaternion
from mic_controller.core.trajectory import RigidMotion, Trajectory
from mic_controller.core.validation import all_finite
from mic_controller.ros_runtime import (
    StartupError,
    declare_checked,
    matchable_subscriptions,
    run_node,
    subscriber_listens,
)
from mic_controller.scenario import ESTIMATORS, LAWS, Scenario, ScenarioError, load_scenario
from mic_controller.wire import (
    WireImage,
    pose_fields,
    raw_input_callback,
    twist_fields,
    vector3_fields,
    wrench_fields,
)
from mic_msgs.msg import EffortCommand, MicState, ObjectReference, SimSensors

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
# /sim/sensors: only the newest tick. In lockstep there is never more than one in flight; in
# real time a controller that falls behind skips to the newest instead of working through a
# queue of old ones.
SIM_SENSORS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
GATE_PATIENCE_S = 5.0  # wait_for_subscriber: warn once when no command went out for this long
GAIN_NAMES = ("m_des", "k_d", "k_p")


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


@dataclass
class Latest:
    """The newest accepted sample of one topic."""

    stamp_ns: int = -1
    received_wall: float = -1.0
    refused_stamp_ns: int = (
        -1
    )  # the newest stamp whose sample was refused (it counts as arrived, stale)
    value: Any = None


@dataclass
class Counters:
    ticks: int = 0
    refused: dict[str, int] = field(default_factory=dict)
    stale_ticks: int = 0
    out_of_order: int = 0  # samples older than the one held, dropped
    nonfinite_efforts: int = 0

    def refuse(self, topic: str) -> None:
        self.refused[topic] = self.refused.get(topic, 0) + 1


def _vector3(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


_ZERO6 = np.zeros(6)


class ReferenceHold:
    """The desired object motion given live by a mic_msgs/ObjectReference: held as given."""

    def __init__(self, motion: RigidMotion) -> None:
        self.motion = motion

    def sample(self, t: float) -> RigidMotion:
        return self.motion


class MicNode(Node):
    """The controller node. Thin: parameters, conversions, timing; the law is the core's."""

    def __init__(self, **node_options: Any) -> None:
        """``node_options``: rclpy Node's keyword arguments (a context, parameter overrides)
        for a MicNode made in a process of one's own; ``mic_node`` itself passes none."""
        super().__init__("mic_node", **node_options)
        scenario_name = self._declare(
            "scenario",
            "",
            "scenario name (config/scenarios) or YAML path: models, grasps, default gains",
        )
        if not scenario_name:
            raise StartupError(
                "mic_node: parameter 'scenario' is required (a name such as paper_1dof, or a YAML path)"
            )
        try:
            self.scenario: Scenario = load_scenario(scenario_name)
        except ScenarioError as exc:
            raise StartupError(f"mic_node: parameter 'scenario': {exc}") from None
        ctl = self.scenario.controller
        law = self._declare("law", ctl.law, f"control law: {', '.join(LAWS)}")
        estimator = self._declare(
            "estimator", ctl.estimator, f"contact-force estimator: {', '.join(ESTIMATORS)}"
        )
        filter_hz = self._declare(
            "estimator_filter_hz",
            ctl.estimator_filter_hz or 0.0,
            "low-pass cutoff of the estimate [Hz]; 0 = none",
            minimum=0.0,
        )
        gains = {}
        for prefix, spec in (("object", ctl.object_gains), ("ee", ctl.ee_gains)):
            for name in GAIN_NAMES:
                gains[f"{prefix}_{name}"] = self._declare(
                    f"{prefix}_{name}",
                    [float(v) for v in getattr(spec, name)],
                    f"{prefix} impedance {name}, diagonal over (x, y, z, rx, ry, rz); live-changeable",
                )
        self.tick_source = self._declare(
            "tick_source",
            "sensors",
            "sensors: a tick per new sensor stamp (lockstep); timer: at control_rate_hz",
        )
        rate = self._declare(
            "control_rate_hz",
            self.scenario.physics.control_rate_hz,
            "timer tick rate [Hz]",
            minimum=1.0,
        )
        self.sensor_timeout_ns = round(
            1e9
            * self._declare(
                "sensor_timeout_s",
                0.05,
                "oldest sensor sample (sensor time) the law may use [s]",
                minimum=0.0,
            )
        )
        self.sensor_timeout_wall = self._declare(
            "sensor_timeout_wall_s",
            0.5,
            "no /joint_states for this long (wall clock): stop commanding [s]",
            minimum=0.0,
        )
        self.publish_per_arm = self._declare(
            "publish_per_arm", True, "also publish /<arm>/effort_controller/commands"
        )
        self.sensor_input = self._declare(
            "sensor_input",
            "topics",
            "topics: /joint_states, the wrist wrenches and /object/odom, as real hardware "
            "publishes them; sim_sensors: the simulation bridge's one-message tick "
            "(/sim/sensors), the same values in one message instead of 3 + n_arms",
        )
        self.wait_for_subscriber = self._declare(
            "wait_for_subscriber",
            "",
            "a node name: send no command until that node subscribes to /mic/effort_command "
            "and /mic/state (mic_run: mic_record, so that the recording holds every command "
            "from the first)",
        )
        if self.sensor_input not in ("topics", "sim_sensors"):
            raise StartupError(
                f"mic_node: parameter 'sensor_input' must be topics or sim_sensors, got {self.sensor_input!r}"
            )
        if law not in LAWS:
            raise StartupError(
                f"mic_node: parameter 'law' must be one of {', '.join(LAWS)}, got {law!r}"
            )
        if estimator not in ESTIMATORS:
            raise StartupError(
                f"mic_node: parameter 'estimator' must be one of {', '.join(ESTIMATORS)}, got {estimator!r}"
            )
        sensor_period_ns = self._sensor_period_ns = round(
            1e9 / self.scenario.physics.control_rate_hz
        )
        if self.sensor_timeout_ns < sensor_period_ns:
            raise StartupError(
                f"mic_node: parameter 'sensor_timeout_s' must be at least one sensor period "
                f"({sensor_period_ns * 1e-9:g} s), got {self.sensor_timeout_ns * 1e-9:g}"
            )
        if self.tick_source not in ("sensors", "timer"):
            raise StartupError(
                f"mic_node: parameter 'tick_source' must be sensors or timer, got {self.tick_source!r}"
            )
        try:
            object_gains = self._gains("object", gains)
            ee_gains = self._gains("ee", gains)
        except ValueError as exc:
            raise StartupError(f"mic_node: {exc}") from None
        scenario = self.scenario
        if filter_hz > 0.0:
            from dataclasses import replace  # noqa: PLC0415

            scenario = replace(
                scenario, controller=replace(ctl, estimator_filter_hz=float(filter_hz))
            )
        try:
            self.controller: CooperativeController = factory.controller(
                scenario, law, estimator, object_gains, ee_gains
            )
        except ValueError as exc:
            raise StartupError(f"mic_node: cannot build the controller: {exc}") from None
        self.trajectory: Trajectory = factory.trajectory(scenario.trajectory)
        self.law = str(law)
        self.estimator = str(estimator)
        self.needs_contact = estimator == "exact"

        # Joint bookkeeping: /joint_states names "<arm>_<joint>", per-arm command order.
        self.arm_names = [a.name for a in scenario.arms]
        self.arm_joints = [
            [topics.joint_state_name(a.name, j) for j in a.joints] for a in scenario.arms
        ]
        self.all_joints = [j for joints in self.arm_joints for j in joints]
        self._name_order: tuple[str, ...] = ()
        self._index: np.ndarray = np.zeros(0, dtype=int)

        self.latest: dict[str, Latest] = {
            topics.JOINT_STATES: Latest(),
            topics.OBJECT_ODOM: Latest(),
        }
        for arm in self.arm_names:
            self.latest[topics.ft_wrench(arm)] = Latest()
        if self.needs_contact:
            self.latest[topics.CONTACT_WRENCH] = Latest()
        self.counters = Counters()
        self._last_tick_ns = -1
        self._warned: set[str] = set()
        self._commanding = True
        self._law_interrupted = False
        self._gate_open = not self.wait_for_subscriber
        self._started_wall = time.monotonic()

        # The per-tick inputs on raw subscriptions, read in place (see _raw_input).
        wrench_topics = [topics.ft_wrench(arm) for arm in self.arm_names]
        if self.needs_contact:
            wrench_topics.append(topics.CONTACT_WRENCH)
        self._wrench_takers = {topic: self._wrench_handlers(topic) for topic in wrench_topics}
        if self.sensor_input == "sim_sensors":
            self._sensors_views: tuple[WireImage, list[Any], _BundleReader] | None = None
            self._subscribe_raw(
                topics.SIM_SENSORS,
                SimSensors,
                self._on_sensors,
                self._on_sensors_image,
                SIM_SENSORS_QOS,
            )
        else:
            self._subscribe_raw(
                topics.JOINT_STATES, JointState, self._on_joints, self._on_joints_image
            )
            self._subscribe_raw(topics.OBJECT_ODOM, Odometry, self._on_odom, self._on_odom_image)
            for topic in wrench_topics:
                on_message, on_image, _ = self._wrench_takers[topic]
                self._subscribe_raw(topic, WrenchStamped, on_message, on_image)
        self.create_subscription(ObjectReference, topics.OBJECT_REFERENCE, self._on_reference, QOS)
        self.pub_arm = [
            self.create_publisher(Float64MultiArray, topics.effort_commands(a), QOS)
            for a in self.arm_names
        ]
        self.pub_cmd = self.create_publisher(EffortCommand, topics.EFFORT_COMMAND, QOS)
        self.pub_state = self.create_publisher(MicState, topics.MIC_STATE, QOS)
        self._desired: RigidMotion | None = None
        # The desired motion at the next sensor stamp, sampled once a tick's command is out:
        # (stamp [ns], the trajectory sampled, its motion).
        self._next_desired: tuple[int, Trajectory, RigidMotion] | None = None
        self._arm_images = [
            WireImage(Float64MultiArray(data=[0.0] * len(j))) for j in self.arm_joints
        ]
        self._cmd = _CommandImage(self.all_joints)
        self._cmd_bytes = self._cmd.image.tobytes()
        self._state = _StateImage(self._make_state_message())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.tick_source == "timer":
            self.create_timer(1.0 / rate, self._on_timer)
        # Wall clock (steady), not sim time: sim time stops exactly when the simulator does.
        self.create_timer(0.1, self._check_liveness, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"scenario {scenario.name}: law {self.law}, estimator {self.estimator}, {len(self.arm_names)} arm(s) "
            f"({', '.join(self.arm_names)}), ticks from {self.tick_source}; sensors from "
            f"{'/sim/sensors' if self.sensor_input == 'sim_sensors' else 'the separate topics'}"
            + (
                f"; no command before {self.wait_for_subscriber} subscribes to its outputs"
                if self.wait_for_subscriber
                else ""
            )
        )

    # ----------------------------------------------------------------- parameters
    def _declare(
        self, name: str, default: Any, description: str, minimum: float | None = None
    ) -> Any:
        return declare_checked(self, name, default, description, minimum)

    def _gains(self, prefix: str, values: dict[str, Any]) -> ImpedanceGains:
        arrays = {}
        for name in GAIN_NAMES:
            key = f"{prefix}_{name}"
            value = np.asarray(values[key], dtype=np.float64)
            if value.shape != (6,) or not np.all(np.isfinite(value)):
                raise ValueError(
                    f"parameter '{key}' must be 6 finite numbers, got {list(values[key])}"
                )
            arrays[name] = value
        try:
            return ImpedanceGains.from_values(arrays["m_des"], arrays["k_d"], arrays["k_p"])
        except ValueError as exc:
            raise ValueError(f"parameters '{prefix}_*': {exc}") from None

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Gains can change live; anything else (and a bad gain) is refused with the reason."""
        updates: dict[str, dict[str, Any]] = {"object": {}, "ee": {}}
        for p in params:
            prefix, _, name = p.name.partition("_")
            if prefix in updates and name in GAIN_NAMES:
                if p.type_ not in (
                    ParameterType.PARAMETER_DOUBLE_ARRAY,
                    Parameter.Type.DOUBLE_ARRAY,
                ):
                    return SetParametersResult(
                        successful=False, reason=f"{p.name} must be an array of 6 doubles"
                    )
                updates[prefix][name] = list(p.value)
            elif p.name != "use_sim_time":
                return SetParametersResult(
                    successful=False, reason=f"{p.name} cannot be changed while running"
                )
        new: dict[str, ImpedanceGains] = {}
        for prefix, changed in updates.items():
            if not changed:
                continue
            current = (
                self.controller.object_gains if prefix == "object" else self.controller.ee_gains
            )
            values = {f"{prefix}_{n}": list(np.diag(getattr(current, n))) for n in GAIN_NAMES}
            values.update({f"{prefix}_{n}": v for n, v in changed.items()})
            try:
                new[prefix] = self._gains(prefix, values)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if "object" in new:
            self.controller.object_gains = new["object"]
        if "ee" in new:
            self.controller.ee_gains = new["ee"]
        if new:
            self.get_logger().info(f"gains changed: {', '.join(p.name for p in params)}")
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- inputs
    def _refuse(self, topic: str, reason: str, stamp_ns: int | None = None) -> None:
        """Count and (once per cause) report a refused sample. Its stamp counts as arrived, so
        that a lockstep tick does not wait for a sample that will never come: it runs with the
        topic stale (gravity compensation)."""
        self.counters.refuse(topic)
        if stamp_ns is not None and topic in self.latest:
            self.latest[topic].refused_stamp_ns = stamp_ns
            if self._first_on_sensors() and topic != topics.JOINT_STATES:
                self._maybe_tick()
        key = f"refused:{topic}:{reason.split(':', maxsplit=1)[0]}"
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(
                f"{topic}: sample refused: {reason} (counted; further ones silently)"
            )

    def _subscribe_raw(
        self,
        topic: str,
        msg_type: type,
        on_message: Callable[[Any], bool],
        on_image: Callable[[WireImage], None],
        qos: QoSProfile = QOS,
    ) -> None:
        """A raw subscription to ``topic`` through :meth:`_raw_input`."""
        self.create_subscription(
            msg_type, topic, self._raw_input(topic, msg_type, on_message, on_image), qos, raw=True
        )

    def _raw_input(
        self,
        topic: str,
        msg_type: type,
        on_message: Callable[[Any], bool],
        on_image: Callable[[WireImage], None],
    ) -> Callable[[bytes], None]:
        """A raw-subscription callback for ``topic`` (:func:`raw_input_callback`); a sample
        that does not deserialize is refused."""
        return raw_input_callback(
            msg_type,
            on_message,
            on_image,
            lambda exc: self._refuse(topic, f"undecodable sample ({type(exc).__name__})"),
        )

    def _on_joints(self, msg: JointState) -> bool:
        stamp = _stamp_ns(msg)
        names = tuple(msg.name)
        if not names:
            self._refuse(topics.JOINT_STATES, "no joint names", stamp)
            return False
        index = self._index
        if names != self._name_order:
            missing = [n for n in self.all_joints if n not in names]
            if missing:
                self._refuse(
                    topics.JOINT_STATES, f"unknown joint names: {missing[:3]} missing", stamp
                )
                return False
            index = self._joint_index(names)
        position, velocity = (
            np.asarray(msg.position, dtype=np.float64),
            np.asarray(msg.velocity, dtype=np.float64),
        )
        if position.shape != (len(names),) or velocity.shape != (len(names),):
            self._refuse(
                topics.JOINT_STATES,
                f"wrong lengths: {len(names)} names, {position.size} positions, {velocity.size} velocities",
                stamp,
            )
            return False
        if not self._take_joints(stamp, position, velocity, index):
            return False
        # Only an accepted sample's order is kept: the in-place path reads the layout of the
        # last accepted sample with it (a refused one must not change it).
        self._name_order, self._index = names, index
        return True

    def _joint_index(self, names: Sequence[str]) -> np.ndarray:
        """Where each controller joint sits in a /joint_states with ``names``."""
        return np.array([list(names).index(n) for n in self.all_joints])

    def _on_joints_image(self, image: WireImage) -> None:
        # The layout of the last accepted sample: the names and lengths are those checked then.
        self._take_joints(
            image.stamp().get_ns(), image.field("position"), image.field("velocity"), self._index
        )

    def _take_joints(
        self, stamp: int, position: np.ndarray, velocity: np.ndarray, index: np.ndarray
    ) -> bool:
        q, qdot = position[index], velocity[index]  # copies, in controller order
        if not (all_finite(q) and all_finite(qdot)):
            self._refuse(topics.JOINT_STATES, "non-finite position or velocity", stamp)
            return False
        self._store(topics.JOINT_STATES, stamp, (q, qdot))
        return True

    def _on_odom(self, msg: Odometry) -> bool:
        p, t = msg.pose.pose, msg.twist.twist
        values = np.array(
            [
                p.position.x,
                p.position.y,
                p.position.z,
                p.orientation.x,
                p.orientation.y,
                p.orientation.z,
                p.orientation.w,
                t.linear.x,
                t.linear.y,
                t.linear.z,
                t.angular.x,
                t.angular.y,
                t.angular.z,
            ],
            dtype=np.float64,
        )
        return self._take_odom(_stamp_ns(msg), values[:7], values[7:])

    def _on_odom_image(self, image: WireImage) -> None:
        self._take_odom(
            image.stamp().get_ns(),
            image.pose("pose.pose"),
            image.twist("twist.twist"),
        )

    def _take_odom(self, stamp: int, pose: np.ndarray, body_twist: np.ndarray) -> bool:
        """pose: position (3) and quaternion x, y, z, w (4); body_twist: linear, angular (6)."""
        try:
            rotation = rotation_from_quaternion(pose[3:])
        except ValueError as exc:
            self._refuse(topics.OBJECT_ODOM, str(exc), stamp)
            return False
        if not (all_finite(pose) and all_finite(body_twist)):
            self._refuse(topics.OBJECT_ODOM, "non-finite pose or twist", stamp)
            return False
        self._store(topics.OBJECT_ODOM, stamp, _object_state(pose, body_twist, rotation))
        return True

    def _wrench_handlers(
        self, topic: str
    ) -> tuple[
        Callable[[WrenchStamped], bool],
        Callable[[WireImage], None],
        Callable[[int, np.ndarray], bool],
    ]:
        """For the wrench topic ``topic``: (take a message, take an image of one, take a
        stamp [ns] and a wrench), each checking what it is given."""

        def on_message(msg: WrenchStamped) -> bool:
            if msg.header.frame_id not in ("", topics.WORLD_FRAME):
                self._refuse(
                    topic,
                    f"frame_id {msg.header.frame_id!r}: wrenches must be in {topics.WORLD_FRAME!r}",
                    _stamp_ns(msg),
                )
                return False
            f, m = msg.wrench.force, msg.wrench.torque
            w = np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=np.float64)
            return take(_stamp_ns(msg), w)

        def on_image(image: WireImage) -> None:
            take(image.stamp().get_ns(), image.wrench("wrench").copy())

        def take(stamp: int, w: np.ndarray) -> bool:
            if not all_finite(w):
                self._refuse(topic, "non-finite wrench", stamp)
                return False
            self._store(topic, stamp, w)
            return True

        return on_message, on_image, take

    # /sim/sensors (sensor_input:=sim_sensors): the parts go through the checks of their own
    # topics, in the order of the separate topics' callbacks, /joint_states (which completes
    # the tick) last.
    def _on_sensors(self, msg: SimSensors) -> bool:
        arms = list(msg.arm_names)
        missing = [a for a in self.arm_names if a not in arms]
        stamp = _stamp_ns(msg.joint_states)
        if missing or len(arms) != len(msg.wrist_wrenches):
            self._refuse(
                topics.SIM_SENSORS,
                f"arm_names: {arms} with {len(msg.wrist_wrenches)} wrist wrenches; "
                f"need one wrench for each of {self.arm_names}",
                stamp,
            )
            return False
        accepted = True
        for arm in self.arm_names:
            on_message, _, _ = self._wrench_takers[topics.ft_wrench(arm)]
            accepted = on_message(msg.wrist_wrenches[arms.index(arm)]) and accepted
        accepted = self._on_odom(msg.object_odom) and accepted
        if self.needs_contact:
            on_message, _, _ = self._wrench_takers[topics.CONTACT_WRENCH]
            accepted = on_message(msg.contact_wrench) and accepted
        return self._on_joints(msg.joint_states) and accepted

    def _on_sensors_image(self, image: WireImage) -> None:
        if self._sensors_views is None or self._sensors_views[0] is not image:
            self._sensors_views = (image, *self._sensor_readers(image))
        _, readers, bundle = self._sensors_views
        if self._take_bundle(bundle):
            return
        for read in readers:
            read()

    def _take_bundle(self, bundle: _BundleReader) -> bool:
        """Take a /sim/sensors image whole, when its parts share one stamp, newer than every
        sample held, and all its values are finite and its quaternion non-zero: the bridge's
        every tick. Then each part is stored as its own reader would store it, and the tick
        runs once. False (nothing taken): the caller takes the parts one by one, with their
        checks, refusals and messages.

        One difference from the parts, by design: the parts try a tick after each part they
        store, so a tick held back (``wait_for_subscriber``) may run on a half-stored sample
        when the gate opens mid-way; the whole image runs it once, complete."""
        stamp = bundle.stamp()
        if stamp is None:
            return False
        for held in bundle.held:
            if held.stamp_ns >= stamp:  # a re-sent, late or restarted sample
                return False
        values = bundle.words[bundle.index]  # one copy: every value the tick reads
        if not all_finite(values):
            return False
        n, odom = bundle.joints, bundle.odom
        pose = values[odom : odom + 7]
        try:
            rotation = rotation_from_quaternion(pose[3:])
        except ValueError:
            return False
        parts: list[Any] = [values[at : at + 6] for at in bundle.wrenches]
        parts.append(_object_state(pose, values[odom + 7 : odom + 13], rotation))
        parts.append((values[:n], values[n : 2 * n]))
        now = time.monotonic()
        for held, value in zip(bundle.held, parts, strict=True):
            held.stamp_ns, held.received_wall, held.value = stamp, now, value
        if self._first_on_sensors():
            self._maybe_tick()
        return True

    def _sensor_readers(self, image: WireImage) -> tuple[list[Callable[[], object]], _BundleReader]:
        """For a /sim/sensors image of an accepted layout: a reader per part that takes it
        from the views (and checks its values), in take order; and the whole-image reader
        of :meth:`_take_bundle`."""
        accepted = deserialize_message(image.tobytes(), SimSensors)  # its names, its order
        arms = list(accepted.arm_names)
        index = self._joint_index(accepted.joint_states.name)
        wrench_topics = [topics.ft_wrench(arm) for arm in self.arm_names]
        wrench_at = [f"wrist_wrenches[{arms.index(arm)}]." for arm in self.arm_names]
        if self.needs_contact:
            wrench_topics.append(topics.CONTACT_WRENCH)
            wrench_at.append("contact_wrench.")

        def wrench_reader(topic: str, at: str) -> Callable[[], object]:
            _, _, take = self._wrench_takers[topic]
            stamp, view = image.stamp(f"{at}header.stamp"), image.wrench(f"{at}wrench")
            return lambda: take(stamp.get_ns(), view.copy())

        readers = [wrench_reader(t, at) for t, at in zip(wrench_topics, wrench_at, strict=True)]
        odom_stamp = image.stamp("object_odom.header.stamp")
        pose = image.pose("object_odom.pose.pose")
        twist = image.twist("object_odom.twist.twist")
        # In the order of the separate topics' callbacks: the arms' wrenches, the odometry,
        # the contact wrench, /joint_states (which completes the tick) last.
        at_odom = len(self.arm_names)
        readers.insert(at_odom, lambda: self._take_odom(odom_stamp.get_ns(), pose, twist))
        js_stamp = image.stamp("joint_states.header.stamp")
        position = image.field("joint_states.position")
        velocity = image.field("joint_states.velocity")
        readers.append(lambda: self._take_joints(js_stamp.get_ns(), position, velocity, index))

        # The whole-image reader: every value in one gather, in the order q, q' (controller
        # order), each wrench (the arms', then the contact's), the pose (7), the body twist (6);
        # each part stored, in that order, where its own reader stores it.
        paths = [f for at in wrench_at for f in wrench_fields(f"{at}wrench")]
        paths += pose_fields("object_odom.pose.pose") + twist_fields("object_odom.twist.twist")
        n, k = len(index), len(wrench_at)
        joints = [image.float64_at(f"joint_states.{f}") + index for f in ("position", "velocity")]
        bundle = _BundleReader(
            words=image.float64_words(),
            index=np.concatenate([*joints, image.float64_index(paths)]),
            stamp=image.common_stamp(
                [f"{at}header.stamp" for at in wrench_at]
                + ["object_odom.header.stamp", "joint_states.header.stamp"]
            ),
            held=[
                self.latest[t] for t in (*wrench_topics, topics.OBJECT_ODOM, topics.JOINT_STATES)
            ],
            joints=n,
            wrenches=[2 * n + 6 * i for i in range(k)],
            odom=2 * n + 6 * k,
        )
        return readers, bundle

    def _on_reference(self, msg: ObjectReference) -> None:
        p = msg.pose
        try:
            rotation = rotation_from_quaternion(
                np.array([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w])
            )
        except ValueError as exc:
            self._refuse(topics.OBJECT_REFERENCE, str(exc))
            return
        twist = np.concatenate([_vector3(msg.twist.linear), _vector3(msg.twist.angular)])
        accel = np.concatenate([_vector3(msg.accel.linear), _vector3(msg.accel.angular)])
        position = _vector3(p.position)
        if not all(all_finite(a) for a in (twist, accel, position)):
            self._refuse(topics.OBJECT_REFERENCE, "non-finite reference")
            return
        self.trajectory = ReferenceHold(RigidMotion(position, rotation, twist, accel))
        self.get_logger().info(
            f"object reference replaced from {topics.OBJECT_REFERENCE}: position {position.round(4).tolist()}"
        )

    def _store(self, topic: str, stamp_ns: int, value: Any) -> None:
        latest = self.latest[topic]
        now = time.monotonic()
        if topic == topics.JOINT_STATES and stamp_ns == self._last_tick_ns:
            # The bridge re-publishes a tick it got no answer for (the answer can be lost while
            # the command topic is still being matched at start-up): answer it again, unchanged.
            # It is a sign of life too: /joint_states is not silent.
            latest.received_wall = now
            self.pub_cmd.publish(self._cmd_bytes)
            return
        if stamp_ns < latest.stamp_ns:
            restarted = (
                latest.stamp_ns - stamp_ns > 1_000_000_000
                or now - latest.received_wall > self.sensor_timeout_wall
            )
            if not restarted:  # a late sample, older than the one held: it must not replace it
                self.counters.out_of_order += 1
                if f"late:{topic}" not in self._warned:
                    self._warned.add(f"late:{topic}")
                    self.get_logger().warning(
                        f"{topic}: a sample stamped {stamp_ns * 1e-9:.3f} s came after one stamped "
                        f"{latest.stamp_ns * 1e-9:.3f} s: dropped (counted; further ones silently)"
                    )
                return
            if topic == topics.JOINT_STATES:
                self._start_over(latest.stamp_ns, stamp_ns)
        latest.stamp_ns = stamp_ns
        latest.received_wall = now
        latest.value = value
        if self._first_on_sensors():
            self._maybe_tick()

    def _start_over(self, held_ns: int, stamp_ns: int) -> None:
        """Sensor time went back by more than a second, or after /joint_states fell silent: a
        restarted simulator. Forget every sample of the old one and start the law afresh."""
        self.get_logger().warning(
            f"{topics.JOINT_STATES}: sensor time went back from {held_ns * 1e-9:.3f} s "
            f"to {stamp_ns * 1e-9:.3f} s (a restarted simulator?): starting over"
        )
        for latest in self.latest.values():
            latest.stamp_ns = latest.refused_stamp_ns = -1
            latest.value = None
        self._last_tick_ns = -1
        self.controller.reset()

    # ----------------------------------------------------------------- ticking
    def _first_on_sensors(self) -> bool:
        """Whether a new sample starts a tick: always with ``tick_source: sensors``; with
        ``timer`` only until the first tick (and again after a restarted simulator). A bridge
        that starts its clock at the first command (sim_node's ``start_after_command``) then
        gets one, and the timer, which runs on that clock, takes over."""
        return self.tick_source == "sensors" or self._last_tick_ns < 0

    def _maybe_tick(self) -> None:
        """Run a tick when every required topic holds a sample of the newest stamp."""
        stamp = self.latest[topics.JOINT_STATES].stamp_ns
        if stamp <= self._last_tick_ns:
            return
        if not self._gate_open and not self._subscriber_is_listening():
            return
        if all(stamp in (s.stamp_ns, s.refused_stamp_ns) for s in self.latest.values()):
            self._tick(stamp)
            return
        # Some topic is behind. Wait for it, unless it is too far behind: then it is stale (and
        # stays so until its sample of a tick's own stamp has arrived before that tick runs).
        if any(stamp - s.stamp_ns > self.sensor_timeout_ns for s in self.latest.values()):
            self._tick(stamp)

    def _on_timer(self) -> None:
        stamp = self.latest[topics.JOINT_STATES].stamp_ns
        if stamp > self._last_tick_ns and self._gate_open:  # _check_liveness opens it
            self._tick(stamp)

    def _subscriber_is_listening(self) -> bool:
        """``wait_for_subscriber`` subscribes to both outputs, and each publisher has matched
        every subscription the graph shows (so the first command reaches it). Then the gate
        stays open."""
        if not subscriber_listens(self, (self.pub_cmd, self.pub_state), self.wait_for_subscriber):
            return False
        self._gate_open = True
        self.get_logger().info(
            f"{self.wait_for_subscriber} subscribes to {topics.EFFORT_COMMAND} and "
            f"{topics.MIC_STATE}: commanding"
        )
        return True

    def _check_liveness(self) -> None:
        if not self._gate_open:
            if self._first_on_sensors():
                self._maybe_tick()  # the held sample, once the subscriber listens
            else:
                self._subscriber_is_listening()
            waited = time.monotonic() - self._started_wall
            if not self._gate_open and waited > GATE_PATIENCE_S and "gate" not in self._warned:
                self._warned.add("gate")
                matched = ", ".join(
                    f"{pub.topic_name}: {pub.get_subscription_count()} matched of "
                    f"{len(matchable_subscriptions(self, pub))} subscriptions"
                    for pub in (self.pub_cmd, self.pub_state)
                )
                self.get_logger().warning(
                    f"no command sent for {waited:.0f} s: waiting for node "
                    f"'{self.wait_for_subscriber}' to subscribe to {topics.EFFORT_COMMAND} and "
                    f"{topics.MIC_STATE} (parameter wait_for_subscriber; {matched})"
                )
        joints = self.latest[topics.JOINT_STATES]
        if joints.received_wall < 0.0:
            return
        silent = time.monotonic() - joints.received_wall
        if silent > self.sensor_timeout_wall and self._commanding:
            self._commanding = False
            self.get_logger().warning(
                f"{topics.JOINT_STATES}: no sample for {silent:.2f} s: not commanding until it returns"
            )

    def _tick(self, stamp: int) -> None:
        started = time.perf_counter()
        self._last_tick_ns = stamp
        if not self._commanding:
            self._commanding = True
            self.get_logger().info(f"{topics.JOINT_STATES}: samples are back: commanding again")
        self._desired = self._desired_at(stamp)
        stale = [
            t
            for t, s in self.latest.items()
            if s.value is None
            or stamp - s.stamp_ns > self.sensor_timeout_ns
            or (s.refused_stamp_ns == stamp and s.stamp_ns != stamp)
        ]
        q_all, qdot_all = self.latest[topics.JOINT_STATES].value
        arms_q = self._split(q_all)
        status = 0
        output: ControlOutput | None = None
        if stale:
            status |= MicState.STATUS_STALE_SENSORS
            self.counters.stale_ticks += 1
            for topic in stale:
                if f"stale:{topic}" not in self._warned:
                    self._warned.add(f"stale:{topic}")
                    self.get_logger().warning(
                        f"{topic}: stale or missing (older than {self.sensor_timeout_ns * 1e-9:g} s of sensor time): "
                        "sending gravity compensation, not the law"
                    )
            efforts = self._gravity(arms_q)
        else:
            for topic in list(self._warned):
                if topic.startswith("stale:"):
                    self._warned.discard(topic)
                    self.get_logger().info(f"{topic[6:]}: fresh again: the law is back in control")
            if self._law_interrupted:  # the estimator's history spans the gap: start it afresh
                self.controller.reset()
                self._law_interrupted = False
            try:
                output = self.controller.step(self._inputs(stamp, arms_q, self._split(qdot_all)))
                efforts = output.efforts
                if self.controller.reference_ticks and "reference" not in self._warned:
                    self._warned.add("reference")
                    self.get_logger().info(
                        f"tick at {stamp * 1e-9:.3f} s computed by the numpy reference: the "
                        "compiled tick does not cover it (core.tick_kernel); further ones are "
                        "not logged"
                    )
            except NonFiniteEffortError as exc:
                status |= MicState.STATUS_NONFINITE_OUTPUT
                self.counters.nonfinite_efforts += 1
                self.get_logger().error(
                    f"{exc}: sending gravity compensation instead", throttle_duration_sec=1.0
                )
                efforts = self._gravity(arms_q)
            except ValueError as exc:
                status |= MicState.STATUS_INPUT_REJECTED
                self.get_logger().error(f"tick refused: {exc}", throttle_duration_sec=1.0)
                efforts = self._gravity(arms_q)
            except Exception as exc:  # a controller must not die of one bad tick
                status |= MicState.STATUS_INPUT_REJECTED
                self.get_logger().error(
                    f"tick failed ({type(exc).__name__}: {exc}): sending gravity compensation",
                    throttle_duration_sec=1.0,
                )
                efforts = self._gravity(arms_q)
        if output is None:
            self._law_interrupted = True
        if not all(all_finite(e) for e in efforts):  # the last guard before the wire
            status |= MicState.STATUS_NONFINITE_OUTPUT
            efforts = [np.zeros_like(e) for e in efforts]
        self._publish(stamp, efforts, output, status, time.perf_counter() - started)
        self.counters.ticks += 1
        # The next tick's desired motion, now that this one's command is out: in lockstep the
        # next sample comes a sensor period on, and the tick waiting for it need not sample.
        following = stamp + self._sensor_period_ns
        self._next_desired = (
            following,
            self.trajectory,
            self.trajectory.sample(following * 1e-9),
        )

    def _desired_at(self, stamp: int) -> RigidMotion:
        """The desired object motion at sensor time ``stamp`` [ns]: the one sampled after the
        last tick when it was for this stamp and the trajectory is still the one sampled."""
        ahead = self._next_desired
        if ahead is not None and ahead[0] == stamp and ahead[1] is self.trajectory:
            return ahead[2]
        return self.trajectory.sample(stamp * 1e-9)

    def _split(self, values: np.ndarray) -> list[np.ndarray]:
        out, offset = [], 0
        for joints in self.arm_joints:
            out.append(values[offset : offset + len(joints)])
            offset += len(joints)
        return out

    def _gravity(self, arms_q: list[np.ndarray]) -> list[np.ndarray]:
        """Gravity compensation of each arm (the safe output), clipped; zeros if even that fails."""
        efforts = []
        for arm, q in zip(self.controller.arms, arms_q, strict=True):
            try:
                tau = arm.gravity_torque(q)
            except ValueError:
                tau = np.zeros(arm.nv)
            limit = arm.effort_limits
            efforts.append(np.where(limit > 0, np.clip(tau, -limit, limit), tau))
        return efforts

    def _inputs(
        self, stamp: int, arms_q: list[np.ndarray], arms_qdot: list[np.ndarray]
    ) -> ControllerInput:
        t = stamp * 1e-9
        arms = [
            ArmState(q, qd, self.latest[topics.ft_wrench(name)].value)
            for name, q, qd in zip(self.arm_names, arms_q, arms_qdot, strict=True)
        ]
        contact = self.latest[topics.CONTACT_WRENCH].value if self.needs_contact else None
        desired = self._desired
        assert desired is not None  # sampled at the start of the tick
        return ControllerInput(t, self.latest[topics.OBJECT_ODOM].value, arms, desired, contact)

    def _publish(
        self,
        stamp: int,
        efforts: list[np.ndarray],
        output: ControlOutput | None,
        status: int,
        compute_s: float,
    ) -> None:
        """Write the tick into the serialized messages and publish their bytes (no message is
        built or converted per tick: see :mod:`mic_controller.wire`)."""
        if self.publish_per_arm:
            for pub, image, e in zip(self.pub_arm, self._arm_images, efforts, strict=True):
                image.field("data")[:] = e
                pub.publish(image.tobytes())
        effort = np.concatenate(efforts)
        cmd = self._cmd
        cmd.stamp.set_ns(stamp)
        cmd.effort[:] = effort
        self._cmd_bytes = cmd.image.tobytes()
        self.pub_cmd.publish(self._cmd_bytes)
        self._fill_state(stamp, effort, output, status, compute_s)
        self.pub_state.publish(self._state.image.tobytes())

    def _make_state_message(self) -> MicState:
        msg = MicState()
        msg.header.frame_id = topics.WORLD_FRAME
        msg.law, msg.estimator = self.law, self.estimator
        msg.arm_names = self.arm_names
        msg.joint_names = self.all_joints
        n = len(self.arm_names)
        msg.ee_wrench_required = [Wrench() for _ in range(n)]
        msg.ee_wrench_internal = [Wrench() for _ in range(n)]
        msg.ee_wrench_measured = [Wrench() for _ in range(n)]
        msg.ee_position_error = [Vector3() for _ in range(n)]
        msg.ee_orientation_error = [Vector3() for _ in range(n)]
        msg.jacobian_damping = [0.0] * n
        msg.effort_commanded = [0.0] * len(self.all_joints)
        msg.effort_unsaturated = [0.0] * len(self.all_joints)
        msg.effort_saturated = [False] * len(self.all_joints)
        return msg

    def _fill_state(
        self,
        stamp: int,
        effort: np.ndarray,
        output: ControlOutput | None,
        status: int,
        compute_s: float,
    ) -> None:
        """Write the tick into /mic/state: its float64 fields in one scatter (``values``, the
        order of :attr:`_StateImage.index`), the stamp, counters, status and flags apart."""
        v = self._state
        v.stamp.set_ns(stamp)
        v.tick[0] = self.counters.ticks
        values = [effort]
        obj = self.latest[topics.OBJECT_ODOM].value
        if obj is None:  # no odometry yet: the pose stays as it was
            values.append(v.object_pose.copy())
        else:
            values += [obj.position, quaternion_from_rotation(obj.rotation)]
        desired = self._desired
        if desired is None:
            values.append(v.object_pose_desired.copy())
        else:
            values += [desired.position, quaternion_from_rotation(desired.rotation)]
        for name in self.arm_names:
            measured = self.latest[topics.ft_wrench(name)].value
            values.append(measured if measured is not None else _ZERO6)
        if output is None:  # safe output: no law ran, its diagnostics are zero
            v.status[0] = status
            v.effort_saturated[:] = False
            values += [effort, v.zero_diagnostics]
            values.append(
                np.array([compute_s, v.grasp_condition_number[0], v.grasp_regularization[0]])
            )
        else:
            d = output.diagnostics
            saturated = np.concatenate(output.saturated)
            if saturated.any():
                status |= MicState.STATUS_EFFORT_SATURATED
            if d.grasp_regularized:
                status |= MicState.STATUS_GRASP_REGULARIZED
            if d.jacobian_damped:
                status |= MicState.STATUS_JACOBIAN_DAMPED
            v.status[0] = status
            v.effort_saturated[:] = saturated
            values += output.efforts_unsaturated
            values += [
                d.object_error,
                d.object_error_rate,
                d.contact_wrench_estimated,
                d.object_wrench_required,
                d.jacobian_damping,
                d.ee_wrench_required.reshape(-1),
                d.ee_wrench_internal.reshape(-1),
                d.ee_error.reshape(-1),
                np.array([compute_s, d.grasp_condition_number, d.grasp_regularization]),
            ]
        v.words[v.index] = np.concatenate(values)


class _CommandImage:
    """/mic/effort_command, serialized, with its stamp and efforts as views."""

    def __init__(self, joint_names: list[str]) -> None:
        self.image = WireImage(
            EffortCommand(joint_names=joint_names, effort=[0.0] * len(joint_names))
        )
        self.stamp = self.image.stamp()
        self.effort = self.image.field("effort")


def _object_state(pose: np.ndarray, body_twist: np.ndarray, rotation: np.ndarray) -> ObjectState:
    """The measured object of an odometry sample: pose = position (3) and quaternion (4),
    ``body_twist`` in nav_msgs/Odometry's child_frame_id (the object's body frame),
    ``rotation`` the quaternion's; the twist goes to the world frame."""
    twist = np.concatenate([rotation @ body_twist[:3], rotation @ body_twist[3:]])
    return ObjectState(pose[:3].copy(), rotation, twist)


@dataclass(frozen=True)
class _BundleReader:
    """Where a /sim/sensors image of one accepted layout keeps what a tick reads.

    ``words[index]`` gathers every value: q and q' (``joints`` each, controller order), the
    wrenches (6 each, at ``wrenches``), the object's pose (7, at ``odom``) and body twist (6).
    ``stamp()``: the parts' common stamp [ns], None if they differ. ``held``: where each part
    is stored, in the order :meth:`MicNode._take_bundle` stores them: the wrenches (the arms',
    then the contact's), the odometry, /joint_states."""

    words: np.ndarray
    index: np.ndarray
    stamp: Callable[[], int | None]
    held: list[Latest]
    joints: int
    wrenches: list[int]
    odom: int


class _StateImage:
    """/mic/state, serialized: its float64 fields as one scatter index, and views of the rest
    (and of the fields a safe-output tick keeps)."""

    def __init__(self, prototype: MicState) -> None:
        im = self.image = WireImage(prototype)
        n = len(prototype.arm_names)
        self.stamp = im.stamp()
        self.tick = im.field("tick")
        self.status = im.field("status")
        self.effort_saturated = im.field("effort_saturated")
        self.grasp_condition_number = im.field("grasp_condition_number")
        self.grasp_regularization = im.field("grasp_regularization")
        self.object_pose = im.pose("object_pose")
        self.object_pose_desired = im.pose("object_pose_desired")

        # The law's diagnostics, in the order of ControlOutput's: e (position, rotation vector),
        # e' (linear, angular), F_c_hat, the object's required wrench, the damping per arm,
        # each arm's required and internal wrench, each arm's e~ (position, rotation vector).
        diagnostics = (
            vector3_fields("object_position_error")
            + vector3_fields("object_orientation_error")
            + twist_fields("object_twist_error")
            + wrench_fields("contact_wrench_estimated")
            + wrench_fields("object_wrench_required")
            + ["jacobian_damping"]
            + [f for i in range(n) for f in wrench_fields(f"ee_wrench_required[{i}]")]
            + [f for i in range(n) for f in wrench_fields(f"ee_wrench_internal[{i}]")]
            + [
                f
                for i in range(n)
                for field in ("ee_position_error", "ee_orientation_error")
                for f in vector3_fields(f"{field}[{i}]")
            ]
        )
        # What _fill_state writes each tick, in its order: the efforts commanded, the measured
        # and desired poses, each arm's measured wrench, the efforts the law computed, its
        # diagnostics, then compute_time_s and the grasp's two numbers.
        self.index = im.float64_index(
            ["effort_commanded"]
            + pose_fields("object_pose")
            + pose_fields("object_pose_desired")
            + [f for i in range(n) for f in wrench_fields(f"ee_wrench_measured[{i}]")]
            + ["effort_unsaturated"]
            + diagnostics
            + ["compute_time_s", "grasp_condition_number", "grasp_regularization"]
        )
        self.words = im.float64_words()
        self.zero_diagnostics = np.zeros(im.float64_index(diagnostics).size)


def main(args: list[str] | None = None) -> int:
    return run_node(MicNode, args if args is not None else sys.argv, executor_kind="events")


if __name__ == "__main__":
    sys.exit(main())
