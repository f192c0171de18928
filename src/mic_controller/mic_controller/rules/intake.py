"""Each input of mic_node checked and converted into the core's numpy values.

A check that fails raises :class:`RefusedError` with the reason (the node counts it, reports it
once per cause, and lets the sample's stamp count as arrived). The message readers take any
object with the fields of the ROS message (``msg.header.stamp.sec``, ...), so this module
needs no message package.

Contracts (see :mod:`mic_controller.topics`): /joint_states names ``<arm>_<joint>``, any order
and any extra joints; positions [rad or m] and velocities, all finite. Contact wrenches, and
wrist wrenches of arms without a sensor frame, in the world frame (``frame_id`` empty or
``world``) [N, N m]; the wrist wrench of an arm with ``arms[].ft_sensor`` in that sensor's
frame (``frame_id`` its name; mapped by :class:`mic_controller.core.ft_sensor.WristSensor`).
A frame_id other than the one expected is refused, naming it. /object/odom: the pose
of the object's centre of mass in the world frame, its twist in the body frame
(nav_msgs/Odometry's ``child_frame_id``), a non-zero quaternion.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mic_controller import topics
from mic_controller.core.laws import ObjectState
from mic_controller.core.spatial import rotation_from_quaternion
from mic_controller.core.trajectory import RigidMotion
from mic_controller.core.validation import all_finite
from mic_controller.rules.samples import Latest


class RefusedError(ValueError):
    """A sample that fails its input's checks; the message is the reason."""


def stamp_ns(msg: Any) -> int:
    """The header stamp of ``msg`` [ns]."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def vector3(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


class JointIntake:
    """/joint_states in the controller's joint order (``joints``: every arm's, in arm order).

    The order of the last accepted sample is kept, so that a sample read in place (a wire
    image of the same layout) is indexed with it; a refused sample never changes it."""

    def __init__(self, joints: Sequence[str]) -> None:
        self.joints = list(joints)
        self.name_order: tuple[str, ...] = ()
        self.index: np.ndarray = np.zeros(0, dtype=int)

    def index_of(self, names: Sequence[str]) -> np.ndarray:
        """Where each controller joint sits in a /joint_states with ``names``."""
        return np.array([list(names).index(n) for n in self.joints])

    def message(
        self, names: Sequence[str], position: Sequence[float], velocity: Sequence[float]
    ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[tuple[str, ...], np.ndarray]]:
        """(q, q') of a message's fields, and the (names, index) to :meth:`accept` if the
        sample is kept; or RefusedError."""
        names = tuple(names)
        if not names:
            raise RefusedError("no joint names")
        index = self.index
        if names != self.name_order:
            missing = [n for n in self.joints if n not in names]
            if missing:
                raise RefusedError(f"unknown joint names: {missing[:3]} missing")
            index = self.index_of(names)
        p = np.asarray(position, dtype=np.float64)
        v = np.asarray(velocity, dtype=np.float64)
        if p.shape != (len(names),) or v.shape != (len(names),):
            raise RefusedError(
                f"wrong lengths: {len(names)} names, {p.size} positions, {v.size} velocities"
            )
        return joint_values(p, v, index), (names, index)

    def accept(self, layout: tuple[tuple[str, ...], np.ndarray]) -> None:
        self.name_order, self.index = layout


def joint_values(
    position: np.ndarray, velocity: np.ndarray, index: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(q, q') in controller order (copies), or RefusedError when not finite."""
    q, qdot = position[index], velocity[index]
    if not (all_finite(q) and all_finite(qdot)):
        raise RefusedError("non-finite position or velocity")
    return q, qdot


def odom_values(msg: Any) -> np.ndarray:
    """A nav_msgs/Odometry's pose (position, quaternion x y z w) and body twist (linear,
    angular): 13 values."""
    p, t = msg.pose.pose, msg.twist.twist
    return np.array(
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


def object_state(pose: np.ndarray, body_twist: np.ndarray, rotation: np.ndarray) -> ObjectState:
    """The measured object of an odometry sample: pose = position (3) and quaternion (4),
    ``body_twist`` in the object's body frame, ``rotation`` the quaternion's; the twist goes
    to the world frame."""
    twist = np.concatenate([rotation @ body_twist[:3], rotation @ body_twist[3:]])
    return ObjectState(pose[:3].copy(), rotation, twist)


def odometry(pose: np.ndarray, body_twist: np.ndarray) -> ObjectState:
    """The object of an odometry sample (``pose`` 7, ``body_twist`` 6), or RefusedError."""
    try:
        rotation = rotation_from_quaternion(pose[3:])
    except ValueError as exc:
        raise RefusedError(str(exc)) from None
    if not (all_finite(pose) and all_finite(body_twist)):
        raise RefusedError("non-finite pose or twist")
    return object_state(pose, body_twist, rotation)


def wrench_frame(frame_id: str, expected: str = topics.WORLD_FRAME) -> None:
    """RefusedError unless ``frame_id`` is ``expected``: the world frame (or empty) for a
    wrench at the grasp point, or an arm's wrist sensor frame (``arms[].ft_sensor.name``).
    The reason's cause (before its first colon) names the frame, so that each unknown frame
    is reported once."""
    if frame_id == expected or (frame_id == "" and expected == topics.WORLD_FRAME):
        return
    if expected == topics.WORLD_FRAME:
        raise RefusedError(
            f"frame_id {frame_id!r} is not a frame mic_node knows: this wrench must be in "
            f"{topics.WORLD_FRAME!r}, at the grasp point (a wrist sensor's own frame needs "
            "its arms[].ft_sensor in the scenario)"
        )
    raise RefusedError(
        f"frame_id {frame_id!r} is not the frame of this arm's wrist sensor: expected "
        f"{expected!r} (the scenario's arms[].ft_sensor.name)"
    )


def wrench_values(msg: Any, frame: str = topics.WORLD_FRAME) -> np.ndarray:
    """A geometry_msgs/WrenchStamped's force and torque (6), its frame checked against
    ``frame`` (:func:`wrench_frame`)."""
    wrench_frame(msg.header.frame_id, frame)
    f, m = msg.wrench.force, msg.wrench.torque
    return np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=np.float64)


def wrench(w: np.ndarray) -> np.ndarray:
    """``w`` (6) if finite, else RefusedError."""
    if not all_finite(w):
        raise RefusedError("non-finite wrench")
    return w


def sensor_arms(arm_names: Sequence[str], wrench_count: int, needed: Sequence[str]) -> list[str]:
    """The arm order of a /sim/sensors sample, or RefusedError unless it has a wrench for each arm
    of ``needed``."""
    arms = list(arm_names)
    if any(a not in arms for a in needed) or len(arms) != wrench_count:
        raise RefusedError(
            f"arm_names: {arms} with {wrench_count} wrist wrenches; "
            f"need one wrench for each of {list(needed)}"
        )
    return arms


@dataclass(frozen=True)
class BundleReader:
    """Where a /sim/sensors image of one accepted layout keeps what a tick reads.

    ``words[index]`` gathers every value: q and q' (``joints`` each, controller order), the
    wrenches (6 each, at ``wrenches``), the object's pose (7, at ``odom``) and body twist (6).
    ``stamp()``: the parts' common stamp [ns], None if they differ. ``held``: where each part
    is stored, in the order :func:`read_whole` returns them: the wrenches (the arms', then the
    contact's), the odometry, /joint_states."""

    words: np.ndarray
    index: np.ndarray
    stamp: Callable[[], int | None]
    held: list[Latest]
    joints: int
    wrenches: list[int]
    odom: int


def read_whole(bundle: BundleReader) -> tuple[int, list[Any]] | None:
    """A /sim/sensors image taken whole: (its stamp, each part's value in ``bundle.held``
    order) when its parts share one stamp, newer than every sample held, all its values are
    finite and its quaternion is non-zero (the bridge's every tick). None otherwise: then the
    parts go one by one through their own checks, refusals and messages."""
    stamp = bundle.stamp()
    if stamp is None:
        return None
    for held in bundle.held:
        if held.stamp_ns >= stamp:  # a re-sent, late or restarted sample
            return None
    values = bundle.words[bundle.index]  # one copy: every value the tick reads
    if not all_finite(values):
        return None
    n, odom = bundle.joints, bundle.odom
    pose = values[odom : odom + 7]
    try:
        rotation = rotation_from_quaternion(pose[3:])
    except ValueError:
        return None
    parts: list[Any] = [values[at : at + 6] for at in bundle.wrenches]
    parts.append(object_state(pose, values[odom + 7 : odom + 13], rotation))
    parts.append((values[:n], values[n : 2 * n]))
    return stamp, parts


class ReferenceHold:
    """The desired object motion given live by a mic_msgs/ObjectReference: held as given."""

    def __init__(self, motion: RigidMotion) -> None:
        self.motion = motion

    def sample(self, t: float) -> RigidMotion:
        return self.motion


def reference(msg: Any) -> ReferenceHold:
    """A mic_msgs/ObjectReference as the desired motion from now on, or RefusedError."""
    p = msg.pose
    try:
        rotation = rotation_from_quaternion(
            np.array([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w])
        )
    except ValueError as exc:
        raise RefusedError(str(exc)) from None
    twist = np.concatenate([vector3(msg.twist.linear), vector3(msg.twist.angular)])
    accel = np.concatenate([vector3(msg.accel.linear), vector3(msg.accel.angular)])
    position = vector3(p.position)
    if not all(all_finite(a) for a in (twist, accel, position)):
        raise RefusedError("non-finite reference")
    return ReferenceHold(RigidMotion(position, rotation, twist, accel))
