"""Rotations and errors on SE(3): rotation vectors instead of Euler angles.

All rotations are 3x3 matrices ``R_world_from_body``; quaternions are (x, y, z, w) as in
ROS messages. The orientation error is the rotation vector of ``R_des R^T`` (world frame),
so it has no singularity short of a half-turn error.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from mic_controller.core.validation import FloatArray, as_finite_array


def skew(v: FloatArray) -> FloatArray:
    """The cross-product matrix [v]x, so that ``skew(a) @ b == np.cross(a, b)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b for 3-vectors; np.cross costs ~20 us a call, this under 1 us."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rotation_from_quaternion(quat_xyzw: FloatArray) -> FloatArray:
    """Rotation matrix of a quaternion (x, y, z, w); it is normalised first.

    Raises ValueError for a zero or non-finite quaternion. (Written out in Python floats: the
    numpy version cost ~8 us a call, most of it building the matrix from numpy scalars.)
    """
    x, y, z, w = as_finite_array("quaternion", quat_xyzw, (4,)).tolist()
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < 1e-9:
        raise ValueError(f"quaternion must be non-zero, got {[x, y, z, w]}")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_from_rotation(rotation: FloatArray) -> FloatArray:
    """Unit quaternion (x, y, z, w) of a rotation matrix, with w >= 0.

    Shepperd's method (the one Eigen's Quaternion(Matrix3) uses), written out here: building a
    ``pin.Quaternion`` from a numpy matrix leaks about 70 bytes a call in this Pinocchio
    build, which a node calling it every tick turns into tens of MB per 10 minutes."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(
        rotation, dtype=np.float64
    ).tolist()
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        x, y, z, w = (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        x, y, z, w = 0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s
    elif m11 >= m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        x, y, z, w = (m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        x, y, z, w = (m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s
    scale = (1.0 if w >= 0.0 else -1.0) / math.sqrt(x * x + y * y + z * z + w * w)
    return np.array([x * scale, y * scale, z * scale, w * scale])


def rotation_vector(rotation: FloatArray) -> FloatArray:
    """The rotation vector (axis times angle [rad]) of a rotation matrix: SO(3) log."""
    return np.asarray(pin.log3(rotation), dtype=np.float64)


def rotation_from_vector(rotation_vec: ArrayLike) -> FloatArray:
    """The rotation matrix of a rotation vector [rad]: SO(3) exp."""
    return np.asarray(pin.exp3(np.asarray(rotation_vec, dtype=np.float64)), dtype=np.float64)


def pose_error(
    position_des: FloatArray,
    rotation_des: FloatArray,
    position: FloatArray,
    rotation: FloatArray,
) -> FloatArray:
    """e = x_des - x as a 6-vector: position error [m], then orientation error [rad].

    The orientation error is the world-frame rotation vector of ``R_des R^T``: the rotation
    that brings the measured orientation onto the desired one.
    """
    error = np.empty(6)
    error[:3] = position_des - position
    error[3:] = pin.log3(np.dot(rotation_des, rotation.T))
    return error


def twist_error(twist_des: FloatArray, twist: FloatArray) -> FloatArray:
    """e' = twist_des - twist (linear [m/s], angular [rad/s]), world frame."""
    return np.asarray(twist_des - twist, dtype=np.float64)
