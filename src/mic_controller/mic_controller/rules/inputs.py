"""Each input of mic_node on its way from a message, or its wire image, to the cycle.

A message (any object with the ROS message's fields) goes through every check of
:mod:`.intake`; a wire image (:class:`mic_controller.wire.WireImage`: a received message of
the last accepted layout, read in place) through the checks of its values. /sim/sensors, the
bridge's one-message tick, is taken whole when it can be (:func:`.intake.read_whole`: one
gather, one finite check), and otherwise part by part through the readers of its topics, in
the order of the separate topics' callbacks, /joint_states (which completes the tick) last.
A sample that fails its checks is refused through the cycle, naming its topic.

The wrist wrench of an arm with a sensor frame (``arms[].ft_sensor``: ``ft_sensors``) arrives
in that frame and is held mapped to the paper's convention
(:meth:`mic_controller.core.ft_sensor.WristSensor.to_object`) at the q and q' of the newest
joint sample: mapped when it arrives, and again with a newer joint sample's before that one
is stored (which may tick), so a tick maps with its own q. The reading itself is kept for that.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from mic_controller import topics
from mic_controller.core.ft_sensor import WristSensor
from mic_controller.rules.intake import (
    BundleReader,
    JointIntake,
    RefusedError,
    joint_values,
    odom_values,
    odometry,
    read_whole,
    sensor_arms,
    stamp_ns,
    wrench,
    wrench_values,
)
from mic_controller.rules.tick_cycle import TickCycle
from mic_controller.wire.fields import pose_fields, twist_fields, wrench_fields


class Inputs:
    """The input paths of one node into ``cycle``; ``decode_sensors``: bytes of a
    /sim/sensors sample -> the message (the node's deserializer); ``ft_sensors``: the wrist
    sensor of each arm that has one, by arm name (:func:`mic_controller.factory.wrist_sensors`)."""

    def __init__(
        self,
        cycle: TickCycle,
        joints: list[str],
        decode_sensors: Callable[[bytes], Any],
        ft_sensors: Mapping[str, WristSensor] | None = None,
    ) -> None:
        self.cycle = cycle
        self.config = cycle.config
        self.joints = JointIntake(joints)
        self.decode_sensors = decode_sensors
        sensors = dict(ft_sensors or {})
        unknown = [a for a in sensors if a not in self.config.arm_names]
        if unknown:
            raise ValueError(f"ft_sensors: {unknown} are not arms of the controller")
        offsets = list(itertools.accumulate(self.config.arm_joints, initial=0))
        # wrist topic -> (the arm's joints in the controller order, its sensor)
        self.ft_sensors = {
            topics.ft_wrench(arm): (slice(offsets[i], offsets[i + 1]), sensors[arm])
            for i, arm in enumerate(self.config.arm_names)
            if arm in sensors
        }
        self._readings: dict[str, tuple[int, np.ndarray]] = {}  # topic: (stamp, reading)
        self.wrench_topics = [topics.ft_wrench(arm) for arm in self.config.arm_names]
        if self.config.needs_contact:
            self.wrench_topics.append(topics.CONTACT_WRENCH)
        self.wrench = {t: self.wrench_handlers(t) for t in self.wrench_topics}
        self.take_whole = True  # /sim/sensors taken whole when it can be
        self._sensors_views: tuple[Any, list[Any], BundleReader] | None = None

    def undecodable(self, topic: str, exc: Exception) -> None:
        self.cycle.refuse(topic, f"undecodable sample ({type(exc).__name__})")

    def take(self, topic: str, stamp: int, read: Callable[[], Any]) -> bool:
        """Store what ``read`` makes of a sample of ``topic``, or refuse it with its reason."""
        try:
            value = read()
        except RefusedError as exc:
            self.cycle.refuse(topic, str(exc), stamp)
            return False
        self.cycle.store(topic, stamp, value)
        return True

    def joints_message(self, msg: Any) -> bool:
        stamp = stamp_ns(msg)
        try:
            values, layout = self.joints.message(msg.name, msg.position, msg.velocity)
        except RefusedError as exc:
            self.cycle.refuse(topics.JOINT_STATES, str(exc), stamp)
            return False
        if self.ft_sensors:
            self._remap(stamp, values)
        self.cycle.store(topics.JOINT_STATES, stamp, values)
        self.joints.accept(layout)  # the in-place path reads the last accepted layout
        return True

    def joints_image(self, image: Any) -> None:
        position, velocity = image.field("position"), image.field("velocity")
        self._take_joints(image.stamp().get_ns(), position, velocity, self.joints.index)

    def _take_joints(self, stamp: int, position: Any, velocity: Any, index: np.ndarray) -> bool:
        if not self.ft_sensors:
            return self.take(
                topics.JOINT_STATES, stamp, lambda: joint_values(position, velocity, index)
            )

        def read() -> tuple[np.ndarray, np.ndarray]:
            values = joint_values(position, velocity, index)
            self._remap(stamp, values)
            return values

        return self.take(topics.JOINT_STATES, stamp, read)

    # -- wrist sensors in their own frames
    def _map(
        self, topic: str, reading: np.ndarray, stamp: int, joints: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        arm, sensor = self.ft_sensors[topic]
        q_all, qdot_all = joints
        return sensor.to_object(reading, q_all[arm], qdot_all[arm], stamp * 1e-9)

    def _wrist(self, topic: str, stamp: int, reading: np.ndarray) -> np.ndarray:
        """The held value of a wrist sensor's ``reading`` (checked, sensor frame) at ``stamp``:
        mapped at the newest joint sample (NaN before there is one: no tick runs then, and
        the first joint sample maps it)."""
        self._readings[topic] = (stamp, reading)
        joints = self.cycle.samples[topics.JOINT_STATES]
        if joints.value is None:
            return np.full(6, np.nan)
        return self._map(topic, reading, joints.stamp_ns, joints.value)

    def _remap(self, stamp: int, joints: tuple[np.ndarray, np.ndarray]) -> None:
        """Map each held wrist reading again at a joint sample (``stamp``, (q, q')) about to be
        stored: not at one older than the sample held (which the cycle drops as late)."""
        if stamp < self.cycle.samples[topics.JOINT_STATES].stamp_ns:
            return
        for topic, (held_ns, reading) in self._readings.items():
            latest = self.cycle.samples[topic]
            if latest.stamp_ns == held_ns:  # the reading of the sample held
                latest.value = self._map(topic, reading, stamp, joints)

    def odom_message(self, msg: Any) -> bool:
        values = odom_values(msg)
        return self._take_odom(stamp_ns(msg), values[:7], values[7:])

    def odom_image(self, image: Any) -> None:
        self._take_odom(image.stamp().get_ns(), image.pose("pose.pose"), image.twist("twist.twist"))

    def _take_odom(self, stamp: int, pose: np.ndarray, body_twist: np.ndarray) -> bool:
        return self.take(topics.OBJECT_ODOM, stamp, lambda: odometry(pose, body_twist))

    def wrench_handlers(
        self, topic: str
    ) -> tuple[
        Callable[[Any], bool],
        Callable[[Any], None],
        Callable[[int, np.ndarray], bool],
    ]:
        """For the wrench topic ``topic``: take a message, an image of one, a stamp [ns] and a
        wrench, each checking what it is given."""

        if topic in self.ft_sensors:
            return self._sensor_handlers(topic)

        def on_message(msg: Any) -> bool:
            return self.take(topic, stamp_ns(msg), lambda: wrench(wrench_values(msg)))

        def on_image(image: Any) -> None:
            take(image.stamp().get_ns(), image.wrench("wrench").copy())

        def take(stamp: int, w: np.ndarray) -> bool:
            return self.take(topic, stamp, lambda: wrench(w))

        return on_message, on_image, take

    def _sensor_handlers(
        self, topic: str
    ) -> tuple[
        Callable[[Any], bool],
        Callable[[Any], None],
        Callable[[int, np.ndarray], bool],
    ]:
        """:meth:`wrench_handlers` of an arm's wrist sensor: its frame expected, and mapped."""
        frame = self.ft_sensors[topic][1].frame

        def on_message(msg: Any) -> bool:
            stamp = stamp_ns(msg)
            return self.take(
                topic, stamp, lambda: self._wrist(topic, stamp, wrench(wrench_values(msg, frame)))
            )

        def on_image(image: Any) -> None:
            take(image.stamp().get_ns(), image.wrench("wrench").copy())

        def take(stamp: int, w: np.ndarray) -> bool:
            return self.take(topic, stamp, lambda: self._wrist(topic, stamp, wrench(w)))

        return on_message, on_image, take

    # /sim/sensors: the parts go through the checks of their own topics, in the order of the
    # separate topics' callbacks, /joint_states (which completes the tick) last.
    def sensors_message(self, msg: Any) -> bool:
        try:
            arms = sensor_arms(msg.arm_names, len(msg.wrist_wrenches), self.config.arm_names)
        except RefusedError as exc:
            self.cycle.refuse(topics.SIM_SENSORS, str(exc), stamp_ns(msg.joint_states))
            return False
        accepted = True
        for arm in self.config.arm_names:
            on_message, _, _ = self.wrench[topics.ft_wrench(arm)]
            accepted = on_message(msg.wrist_wrenches[arms.index(arm)]) and accepted
        accepted = self.odom_message(msg.object_odom) and accepted
        if self.config.needs_contact:
            on_message, _, _ = self.wrench[topics.CONTACT_WRENCH]
            accepted = on_message(msg.contact_wrench) and accepted
        return self.joints_message(msg.joint_states) and accepted

    def sensors_image(self, image: Any) -> None:
        if self._sensors_views is None or self._sensors_views[0] is not image:
            self._sensors_views = (image, *self._sensor_readers(image))
        _, readers, bundle = self._sensors_views
        whole = read_whole(bundle) if self.take_whole else None
        if whole is not None:
            if self.ft_sensors:
                self._map_whole(*whole)
            self.cycle.store_whole(bundle.held, *whole)
            return
        for read in readers:
            read()

    def _map_whole(self, stamp: int, parts: list[Any]) -> None:
        """The wrist readings of a /sim/sensors tick taken whole (:func:`.read_whole`: the arms'
        wrenches first, /joint_states last), mapped in place at its own joint sample."""
        for i, arm in enumerate(self.config.arm_names):
            topic = topics.ft_wrench(arm)
            if topic in self.ft_sensors:
                self._readings[topic] = (stamp, parts[i])
                parts[i] = self._map(topic, parts[i], stamp, parts[-1])

    def _sensor_readers(self, image: Any) -> tuple[list[Callable[[], object]], BundleReader]:
        """For a /sim/sensors image of an accepted layout: a reader per part, in take order,
        and the whole-image reader of :func:`.read_whole`."""
        accepted = self.decode_sensors(image.tobytes())  # its names, its order
        arms = list(accepted.arm_names)
        index = self.joints.index_of(accepted.joint_states.name)
        wrench_topics = [topics.ft_wrench(arm) for arm in self.config.arm_names]
        wrench_at = [f"wrist_wrenches[{arms.index(arm)}]." for arm in self.config.arm_names]
        if self.config.needs_contact:
            wrench_topics.append(topics.CONTACT_WRENCH)
            wrench_at.append("contact_wrench.")

        def wrench_reader(topic: str, at: str) -> Callable[[], object]:
            _, _, take = self.wrench[topic]
            stamp, view = image.stamp(f"{at}header.stamp"), image.wrench(f"{at}wrench")
            return lambda: take(stamp.get_ns(), view.copy())

        readers = [wrench_reader(t, at) for t, at in zip(wrench_topics, wrench_at, strict=True)]
        odom_stamp = image.stamp("object_odom.header.stamp")
        pose, twist = image.pose("object_odom.pose.pose"), image.twist("object_odom.twist.twist")
        # In the order of the separate topics' callbacks: the arms' wrenches, the odometry,
        # the contact wrench, /joint_states (which completes the tick) last.
        readers.insert(
            len(self.config.arm_names), lambda: self._take_odom(odom_stamp.get_ns(), pose, twist)
        )
        js_stamp = image.stamp("joint_states.header.stamp")
        position, velocity = (
            image.field("joint_states.position"),
            image.field("joint_states.velocity"),
        )
        readers.append(lambda: self._take_joints(js_stamp.get_ns(), position, velocity, index))
        # The whole image in one gather: q, q' (controller order), each wrench (the arms', then
        # the contact's), the pose (7), the body twist (6).
        paths = [f for at in wrench_at for f in wrench_fields(f"{at}wrench")]
        paths += pose_fields("object_odom.pose.pose") + twist_fields("object_odom.twist.twist")
        n, k = len(index), len(wrench_at)
        joints = [image.float64_at(f"joint_states.{f}") + index for f in ("position", "velocity")]
        bundle = BundleReader(
            words=image.float64_words(),
            index=np.concatenate([*joints, image.float64_index(paths)]),
            stamp=image.common_stamp(
                [f"{at}header.stamp" for at in wrench_at]
                + ["object_odom.header.stamp", "joint_states.header.stamp"]
            ),
            held=[
                self.cycle.samples[t]
                for t in (*wrench_topics, topics.OBJECT_ODOM, topics.JOINT_STATES)
            ],
            joints=n,
            wrenches=[2 * n + 6 * i for i in range(k)],
            odom=2 * n + 6 * k,
        )
        return readers, bundle
