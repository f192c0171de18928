"""Desired object motion, and the end-effector motion the grasp constraint implies (Eq. 16).

A trajectory is sampled as a :class:`RigidMotion`: pose, twist and acceleration of a frame
in the world frame. Rotations move about a fixed world axis, so the angular velocity and
acceleration are the path parameter's derivatives times that axis.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from mic_controller.core.spatial import rotation_from_vector, rotation_vector
from mic_controller.core.validation import FloatArray, as_finite_array, as_positive


@dataclass(frozen=True)
class RigidMotion:
    """Pose, twist and acceleration of a frame, world frame.

    position [m] (3), rotation (3x3, world from frame), twist (6: linear of the frame origin
    [m/s], angular [rad/s]), accel (6: [m/s^2], [rad/s^2]).
    """

    position: FloatArray
    rotation: FloatArray
    twist: FloatArray
    accel: FloatArray


class Trajectory(Protocol):
    """Anything that gives the desired object motion at time t [s]."""

    def sample(self, t: float) -> RigidMotion: ...


@dataclass(frozen=True)
class _Segment:
    """A straight line in position and a fixed-axis rotation ``exp(s delta_rotvec) R_start``,
    sampled at a path parameter s with rates ds [1/s] and dds [1/s^2]."""

    start_position: FloatArray
    start_rotation: FloatArray
    delta_position: FloatArray
    delta_rotvec: FloatArray
    # (delta_position, delta_rotvec) as one 6-vector, and whether it rotates at all: what
    # at() needs every tick, computed once.
    delta: FloatArray = field(init=False, repr=False)
    rotates: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "delta", np.concatenate([self.delta_position, self.delta_rotvec]))
        object.__setattr__(self, "rotates", bool(np.any(self.delta_rotvec != 0.0)))

    @classmethod
    def between(
        cls,
        start_position: ArrayLike,
        start_rotation: ArrayLike | None,
        goal_position: ArrayLike,
        goal_rotation: ArrayLike | None,
    ) -> _Segment:
        """The straight line and fixed-axis rotation from start to goal (no rotation: identity)."""
        p0 = as_finite_array("start_position", start_position, (3,))
        R0 = (
            np.eye(3)
            if start_rotation is None
            else as_finite_array("start_rotation", start_rotation, (3, 3))
        )
        p1 = as_finite_array("goal_position", goal_position, (3,))
        R1 = (
            np.eye(3)
            if goal_rotation is None
            else as_finite_array("goal_rotation", goal_rotation, (3, 3))
        )
        return cls(p0, R0, p1 - p0, rotation_vector(R1 @ R0.T))

    def at(self, s: float, ds: float, dds: float) -> RigidMotion:
        """The motion at path parameter s: twist and acceleration are the rates times the
        displacement (the angular part along the fixed axis). Without a rotation the start's
        orientation is the motion's, exactly as exp(0) R_start gives it."""
        if self.rotates:
            rotation = rotation_from_vector(s * self.delta_rotvec) @ self.start_rotation
        else:
            rotation = self.start_rotation.copy()
        return RigidMotion(
            self.start_position + s * self.delta_position,
            rotation,
            ds * self.delta,
            dds * self.delta,
        )


class HeldPose:
    """A constant pose: zero twist and acceleration."""

    def __init__(self, position: ArrayLike, rotation: ArrayLike | None = None) -> None:
        self._motion = RigidMotion(
            as_finite_array("position", position, (3,)),
            np.eye(3) if rotation is None else as_finite_array("rotation", rotation, (3, 3)),
            np.zeros(6),
            np.zeros(6),
        )

    def sample(self, t: float) -> RigidMotion:
        return self._motion


class ExponentialApproach:
    """x_des(t) = goal + (start - goal) exp(-(t - t0) / tau) for t >= t0 (at rest at start before t0).

    The paper's case study (Sec. IV) uses x3_des = 1 - e^-t: start 0, goal 1 m, tau = 1 s.
    """

    def __init__(
        self,
        start_position: ArrayLike,
        goal_position: ArrayLike,
        time_constant: float = 1.0,
        start_rotation: ArrayLike | None = None,
        goal_rotation: ArrayLike | None = None,
        t0: float = 0.0,
    ) -> None:
        self._segment = _Segment.between(
            start_position, start_rotation, goal_position, goal_rotation
        )
        self._tau = as_positive("time_constant", time_constant)
        self._t0 = float(t0)

    def sample(self, t: float) -> RigidMotion:
        if t < self._t0:
            return self._segment.at(0.0, 0.0, 0.0)
        decay = math.exp(-(t - self._t0) / self._tau)
        return self._segment.at(1.0 - decay, decay / self._tau, -decay / self._tau**2)


class MinimumJerk:
    """Minimum-jerk point-to-point motion from start (t <= t0) to goal (t >= t0 + duration).

    s(u) = 10 u^3 - 15 u^4 + 6 u^5 with u = (t - t0) / duration: zero velocity and
    acceleration at both ends.
    """

    def __init__(
        self,
        start_position: ArrayLike,
        goal_position: ArrayLike,
        duration: float,
        start_rotation: ArrayLike | None = None,
        goal_rotation: ArrayLike | None = None,
        t0: float = 0.0,
    ) -> None:
        self._segment = _Segment.between(
            start_position, start_rotation, goal_position, goal_rotation
        )
        self._duration = as_positive("duration", duration)
        self._t0 = float(t0)

    def sample(self, t: float) -> RigidMotion:
        u = min(max((t - self._t0) / self._duration, 0.0), 1.0)
        T = self._duration
        s = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
        ds = 30.0 * u * u * (1.0 - u) ** 2 / T
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / T**2
        return self._segment.at(s, ds, dds)


class Piecewise:
    """Trajectories one after the other: each piece owns [its start time, the next one's)."""

    def __init__(self, pieces: list[tuple[float, Trajectory]]) -> None:
        if not pieces:
            raise ValueError("a trajectory sequence needs at least one piece")
        starts = [float(t) for t, _ in pieces]
        if any(b <= a for a, b in itertools.pairwise(starts)):
            raise ValueError(f"sequence start times must increase, got {starts}")
        self._starts = starts
        self._pieces = [piece for _, piece in pieces]

    def sample(self, t: float) -> RigidMotion:
        index = 0
        for i, start in enumerate(self._starts):
            if t >= start:
                index = i
        return self._pieces[index].sample(t)


def grasp_point_motion(
    object_motion: RigidMotion,
    r_com_to_grasp_body: FloatArray,
    rotation_object_to_grasp: FloatArray,
) -> RigidMotion:
    """Motion of a grasp frame rigidly attached to the object: the grasp constraint (Eq. 16).

    ``r_com_to_grasp_body`` [m] is the grasp point in the object's body frame,
    ``rotation_object_to_grasp`` the grasp frame's orientation relative to the object.
    Rigid-body kinematics with r = R r_body (world):
    p_e = p + r, v_e = v + w x r, a_e = a + alpha x r + w x (w x r), R_e = R R_og,
    w_e = w, alpha_e = alpha.
    """
    R = object_motion.rotation
    r = R.dot(r_com_to_grasp_body)
    r0, r1, r2 = r.tolist()  # in floats: cheaper than a numpy call per 3-vector product
    v0, v1, v2, w0, w1, w2 = object_motion.twist.tolist()
    twist = np.array(
        [v0 + (w1 * r2 - w2 * r1), v1 + (w2 * r0 - w0 * r2), v2 + (w0 * r1 - w1 * r0), w0, w1, w2]
    )
    accel = grasp_point_acceleration(object_motion.accel, object_motion.twist[3:], r)
    return RigidMotion(object_motion.position + r, R.dot(rotation_object_to_grasp), twist, accel)


def grasp_point_acceleration(
    accel: FloatArray, angular_velocity: FloatArray, r: FloatArray
) -> FloatArray:
    """The acceleration (a_e, alpha_e) = (a + alpha x r + w x (w x r), alpha) of the point r [m]
    (world, from the centre of mass) of a rigid body with acceleration ``accel`` = (a, alpha)
    at its centre of mass and angular velocity w (Eq. 16, differentiated)."""
    a0, a1, a2, b0, b1, b2 = accel.tolist()  # b: alpha; in floats, as above
    w0, w1, w2 = angular_velocity.tolist()
    r0, r1, r2 = r.tolist()
    c0, c1, c2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0  # w x r
    return np.array(
        [
            a0 + (b1 * r2 - b2 * r1) + (w1 * c2 - w2 * c1),
            a1 + (b2 * r0 - b0 * r2) + (w2 * c0 - w0 * c2),
            a2 + (b0 * r1 - b1 * r0) + (w0 * c1 - w1 * c0),
            b0,
            b1,
            b2,
        ]
    )
