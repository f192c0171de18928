"""A wrist force/torque sensor as hardware gives it: its own frame, the tool below it.

The sensor sits between the flange (the arm's side) and the tool (the hand, the gripper:
everything between the sensor and the grasp point). It measures the wrench that the **tool
side applies on the flange side**, referred to the sensor frame's origin o and expressed in
the sensor frame S: ``reading = (f_S, n_S)`` [N, N m].

The tool is a rigid body of mass m [kg], centre of mass c (from o, in S) [m] and inertia
I_c about its centre of mass (in S) [kg m^2]. Newton-Euler on the tool, with the wrench the
end-effector applies on the object (f, n) at the end-effector point e (world frame, the
paper's convention: the object pushes back on the tool with (-f, -n)), gravity g, the tool's
centre-of-mass acceleration a_c, angular velocity w and acceleration al (world):

    F = R_S f_S = m (g - a_c) - f
    N = R_S n_S = r_c x m (g - a_c) - (I al + w x I w) - (r_e x f + n)

with r_c = R_S c, r_e = e - o and I = R_S I_c R_S^T. :func:`sensor_reading` is that model
(what a simulator publishes); :func:`wrench_on_object` solves it for (f, n) (what the
controller needs), given the sensor's pose and the end-effector point from its own
kinematics, the reading with its bias removed, and optionally the tool's motion (without it,
the tool's inertial wrench is left in: see :class:`ToolMotion`).

:func:`estimate_tool_and_bias` is the calibration: the tool hanging free (nothing grasped)
at rest in several orientations; a linear least-squares fit of m, m c and the constant bias
(force, torque) to the readings. Never tare while the object is held: the object's weight
and the squeeze would become "bias".

Units SI; vectors in the world frame unless the name says S (sensor frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from mic_controller.core.arm_model import ArmModel
from mic_controller.core.validation import FloatArray, as_finite_array


def _skew(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class Tool:
    """The rigid tool below the sensor: ``mass`` [kg], ``com`` [m] (from the sensor origin, in
    the sensor frame) and ``inertia`` [kg m^2] about its centre of mass, sensor frame."""

    mass: float = 0.0
    com: FloatArray = field(default_factory=lambda: np.zeros(3))
    inertia: FloatArray = field(default_factory=lambda: np.zeros((3, 3)))

    @staticmethod
    def create(mass: float, com: ArrayLike, inertia: ArrayLike | None = None) -> Tool:
        if not np.isfinite(mass) or mass < 0.0:
            raise ValueError(f"mass must be a finite number >= 0, got {mass!r}")
        matrix = (
            np.zeros((3, 3)) if inertia is None else as_finite_array("inertia", inertia, (3, 3))
        )
        return Tool(float(mass), as_finite_array("com", com, (3,)), matrix)


@dataclass(frozen=True)
class ToolMotion:
    """The tool's motion (world frame): ``com_acceleration`` a_c [m/s^2] of its centre of
    mass, ``angular_velocity`` w [rad/s], ``angular_acceleration`` al [rad/s^2]."""

    com_acceleration: FloatArray
    angular_velocity: FloatArray
    angular_acceleration: FloatArray


def _tool_load(
    rotation: FloatArray, tool: Tool, gravity: FloatArray, motion: ToolMotion | None
) -> FloatArray:
    """The tool's own part of the reading, world axes, about o: (m (g - a_c), r_c x m (g - a_c)
    - (I al + w x I w))."""
    r_c = rotation @ tool.com
    accel = gravity if motion is None else gravity - motion.com_acceleration
    force = tool.mass * accel
    moment = np.cross(r_c, force)
    if motion is not None:
        inertia = rotation @ tool.inertia @ rotation.T
        w = motion.angular_velocity
        moment -= inertia @ motion.angular_acceleration + np.cross(w, inertia @ w)
    return np.concatenate([force, moment])


def sensor_reading(
    rotation: ArrayLike,
    origin: ArrayLike,
    ee_point: ArrayLike,
    wrench_on_object: ArrayLike,
    tool: Tool,
    gravity: ArrayLike,
    motion: ToolMotion | None = None,
) -> FloatArray:
    """What the sensor measures (6, sensor frame, about its origin; no bias, no noise): the
    tool on the flange, with the end-effector applying ``wrench_on_object`` (world, at
    ``ee_point``) on the object. ``rotation`` (world from sensor) and ``origin`` [m]: the
    sensor frame's pose. ``motion`` None: the tool at rest (its weight only)."""
    R = as_finite_array("rotation", rotation, (3, 3))
    w = as_finite_array("wrench_on_object", wrench_on_object, (6,))
    r_e = as_finite_array("ee_point", ee_point, (3,)) - as_finite_array("origin", origin, (3,))
    load = _tool_load(R, tool, as_finite_array("gravity", gravity, (3,)), motion)
    force = load[:3] - w[:3]
    moment = load[3:] - np.cross(r_e, w[:3]) - w[3:]
    return np.concatenate([R.T @ force, R.T @ moment])


def wrench_on_object(
    rotation: ArrayLike,
    origin: ArrayLike,
    ee_point: ArrayLike,
    reading: ArrayLike,
    tool: Tool,
    gravity: ArrayLike,
    motion: ToolMotion | None = None,
) -> FloatArray:
    """The inverse of :func:`sensor_reading`: the wrench (6, world) the end-effector applies on
    the object at ``ee_point``, from a ``reading`` (sensor frame, its bias removed), the
    sensor's pose and the tool (its gravity removed, and its inertial wrench when ``motion``
    is given)."""
    R = as_finite_array("rotation", rotation, (3, 3))
    s = as_finite_array("reading", reading, (6,))
    r_e = as_finite_array("ee_point", ee_point, (3,)) - as_finite_array("origin", origin, (3,))
    load = _tool_load(R, tool, as_finite_array("gravity", gravity, (3,)), motion)
    force = load[:3] - R @ s[:3]
    moment = load[3:] - R @ s[3:] - np.cross(r_e, force)
    return np.concatenate([force, moment])


class MotionDifference:
    """The tool's motion from the sensor frame's twist, sample by sample: the centre of mass's
    velocity v_c = v_o + w x r_c and w, differenced backwards over the sample period (the mean
    acceleration over the last period: half a period late). The first sample, and the first
    after :meth:`reset`, has zero acceleration; a second sample at the same time gets the
    motion of the first."""

    def __init__(self, tool: Tool) -> None:
        self.tool = tool
        self._last: tuple[float, FloatArray, ToolMotion] | None = None

    def reset(self) -> None:
        self._last = None

    def __call__(self, rotation: FloatArray, twist: FloatArray, t: float) -> ToolMotion:
        """The motion at time ``t`` [s] of the sensor frame at ``rotation`` (world from sensor)
        with ``twist`` (6, world: its origin's velocity, angular velocity)."""
        w = twist[3:]
        velocity = np.concatenate([twist[:3] + np.cross(w, rotation @ self.tool.com), w])
        last = self._last
        if last is not None and t == last[0]:
            return last[2]
        zero = np.zeros(3)
        if last is None or not t > last[0]:
            motion = ToolMotion(zero, w.copy(), zero)
        else:
            accel = (velocity - last[1]) / (t - last[0])
            motion = ToolMotion(accel[:3], w.copy(), accel[3:])
        self._last = (t, velocity, motion)
        return motion


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`estimate_tool_and_bias`: the tool's ``mass`` [kg] and ``com`` [m]
    (sensor frame), the sensor's ``bias`` (6: force [N], torque [N m], sensor frame), and the
    RMS residual of the fit (force [N], torque [N m])."""

    mass: float
    com: FloatArray
    bias: FloatArray
    residual_rms: tuple[float, float]


def estimate_tool_and_bias(
    rotations: Sequence[ArrayLike], readings: Sequence[ArrayLike], gravity: ArrayLike
) -> Calibration:
    """Least-squares calibration from readings (6, sensor frame) taken with the tool hanging
    free and at rest, the sensor frame at ``rotations`` (world from sensor, from the arm's
    kinematics). At rest, with g_S = R^T g:

        f_S = m g_S + b_f,    n_S = c x m g_S + b_n = -[g_S]x (m c) + b_n

    linear in (m, b_f) and in (m c, b_n). Three orientations whose g_S span 3-D at least
    (more, spread over the sphere, average the noise out); else ValueError."""
    g = as_finite_array("gravity", gravity, (3,))
    Rs = [as_finite_array("rotations", R, (3, 3)) for R in rotations]
    ss = [as_finite_array("readings", s, (6,)) for s in readings]
    if len(Rs) != len(ss) or len(Rs) < 3:
        raise ValueError(
            f"need at least 3 orientations with one reading each, got {len(Rs)} and {len(ss)}"
        )
    g_s = np.array([R.T @ g for R in Rs])
    if np.linalg.matrix_rank(g_s, tol=1e-6 * float(np.linalg.norm(g))) < 3:
        raise ValueError("the orientations' gravity directions must span 3-D (tilt the tool)")
    eye = np.eye(3)
    A_f = np.vstack([np.column_stack([gk, eye]) for gk in g_s])  # (3k x 4): m, b_f
    A_n = np.vstack([np.hstack([-_skew(gk), eye]) for gk in g_s])  # (3k x 6): m c, b_n
    y_f = np.concatenate([s[:3] for s in ss])
    y_n = np.concatenate([s[3:] for s in ss])
    x_f = np.linalg.lstsq(A_f, y_f, rcond=None)[0]
    x_n = np.linalg.lstsq(A_n, y_n, rcond=None)[0]
    mass = float(x_f[0])
    com = x_n[:3] / mass if abs(mass) > 1e-9 else np.zeros(3)
    res_f = float(np.sqrt(np.mean((A_f @ x_f - y_f) ** 2)))
    res_n = float(np.sqrt(np.mean((A_n @ x_n - y_n) ** 2)))
    return Calibration(mass, com, np.concatenate([x_f[1:], x_n[3:]]), (res_f, res_n))


class WristSensor:
    """One arm's sensor as the controller reads it: the sensor frame ``frame`` of ``arm``'s
    model (:meth:`ArmModel.add_frame`), the ``tool`` below it, the sensor's constant ``bias``
    (6, sensor frame) and ``gravity`` [m/s^2] (world).

    :meth:`to_object` maps a reading to the paper's convention through the model's forward
    kinematics at the measured q: the sensor's pose and the end-effector point (no tf2). The
    tool's gravity is removed always; its inertial wrench only with ``remove_inertia``, from
    the model's sensor-frame twist J_S q' at the measured q and q', differenced over the
    joint samples (:class:`MotionDifference`): the controller has no q'', and J q'' + J' q'
    would need it. The difference amplifies joint-velocity noise (sigma_a ~ sqrt(2) sigma_v /
    dt), hence off by default."""

    def __init__(
        self,
        arm: ArmModel,
        frame: str,
        tool: Tool,
        bias: ArrayLike,
        gravity: ArrayLike,
        remove_inertia: bool = False,
    ) -> None:
        arm.frame_states([frame], np.zeros(arm.nv), np.zeros(arm.nv))  # the frame exists
        self.arm = arm
        self.frame = frame
        self.tool = tool
        self.bias = as_finite_array("bias", bias, (6,))
        self.gravity = as_finite_array("gravity", gravity, (3,))
        self.remove_inertia = remove_inertia
        self._frames = (frame, arm.ee_frame_name)
        self._difference = MotionDifference(tool)

    def reset(self) -> None:
        """Forget the motion history (a restarted simulator)."""
        self._difference.reset()

    def to_object(
        self, reading: FloatArray, q: FloatArray, qdot: FloatArray, t: float
    ) -> FloatArray:
        """The wrench (6, world) the end-effector applies on the object at its end-effector
        point, from ``reading`` (6, sensor frame, as measured: bias included) at joint
        positions ``q`` and velocities ``qdot`` (command order) sampled at ``t`` [s]."""
        (origin, rotation, twist), (ee_point, _, _) = self.arm.frame_states(self._frames, q, qdot)
        motion = self._difference(rotation, twist, t) if self.remove_inertia else None
        return wrench_on_object(
            rotation, origin, ee_point, reading - self.bias, self.tool, self.gravity, motion
        )
