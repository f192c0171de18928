"""Each input of mic_node on its way from a message, or its wire image, to the cycle.

A message (any object with the ROS message's fields) goes through every check of
:mod:`.intake`; a wire image (:class:`mic_controller.wire.WireImage`: a received message of
the last accepted layout, read in place) through the checks of its values. /sim/sensors, the
bridge's one-message tick, is taken whole when it can be (:func:`.intake.read_whole`: one
gather, one finite check), and otherwise part by part through the readers of its topics, in
the order of the separate topics' callbacks, /joint_states (which completes the tick) last.
A sample that fails its checks is refused through the cycle, naming its topic.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from mic_controller import topics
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
    /sim/sensors sample -> the message (the node's deserializer)."""

    def __init__(
        self, cycle: TickCycle, joints: list[str], decode_sensors: Callable[[bytes], Any]
    ) -> None:
        self.cycle = cycle
        self.config = cycle.config
        self.joints = JointIntake(joints)
        self.decode_sensors = decode_sensors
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
        self.cycle.store(topics.JOINT_STATES, stamp, values)
        self.joints.accept(layout)  # the in-place path reads the last accepted layout
        return True

    def joints_image(self, image: Any) -> None:
        position, velocity = image.field("position"), image.field("velocity")
        self._take_joints(image.stamp().get_ns(), position, velocity, self.joints.index)

    def _take_joints(self, stamp: int, position: Any, velocity: Any, index: np.ndarray) -> bool:
        return self.take(
            topics.JOINT_STATES, stamp, lambda: joint_values(position, velocity, index)
        )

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

        def on_message(msg: Any) -> bool:
            return self.take(topic, stamp_ns(msg), lambda: wrench(wrench_values(msg)))

        def on_image(image: Any) -> None:
            take(image.stamp().get_ns(), image.wrench("wrench").copy())

        def take(stamp: int, w: np.ndarray) -> bool:
            return self.take(topic, stamp, lambda: wrench(w))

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
            self.cycle.store_whole(bundle.held, *whole)
            return
        for read in readers:
            read()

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
