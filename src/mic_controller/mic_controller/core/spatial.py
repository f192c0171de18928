"""Rotations and errors on SE(3): rotation vectors instead of Euler angles.

All rotations are 3x3 matrices ``R_world_from_body``; quaternions are (x, y, z, w) as in
ROS messages. The orientation error is the rotation vector of ``R_des R^T`` (world frame),
so it has no singularity short of a half-turn error.
"""

from __future__ import annotations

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

    Raises ValueError for a zero or non-finite quaternion.
    """
    q = as_finite_array("quaternion", quat_xyzw, (4,))
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise ValueError(f"quaternion must be non-zero, got {q.tolist()}")
    x, y, z, w = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_from_rotation(rotation: FloatArray) -> FloatArray:
    """Unit quaternion (x, y, z, w) of a rotation matrix, with w >= 0."""
    quat = pin.Quaternion(np.asarray(rotation, dtype=np.float64))
    xyzw = np.array([quat.x, quat.y, quat.z, quat.w])
    return xyzw if xyzw[3] >= 0.0 else -xyzw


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
