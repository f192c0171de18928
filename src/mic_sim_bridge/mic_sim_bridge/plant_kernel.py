"""The per-physics-step arithmetic of :class:`~mic_sim_bridge.plants.MultibodyPlant`, compiled.

Each physics step the dual-arm plant turns what PyBullet reports (the object's pose and
twist, each end-effector link's state) into the forces it applies: each compliant grasp's
6-DOF spring-damper wrench and the wall's penalty wrench. Written with numpy, that is about
a hundred small-array calls per step, and at half a microsecond or more each the calls, not
the arithmetic, were most of a control period's simulation (~250 of ~300 us at 2 substeps,
two arms, against ~40 us inside ``stepSimulation``). Here it is one numba function a step
(:func:`substep_forces`) on packed float64 rows:

- object row (``OBJECT``, 13): position [m] (3), quaternion (x, y, z, w) (4), linear velocity
  [m/s] (3), angular velocity [rad/s] (3), world frame, as getBasePositionAndOrientation and
  getBaseVelocity give them;
- link row (``LINK``, 16), per arm: the end-effector link frame's position (3) and
  quaternion (4) (getLinkState's [4], [5]), the link's centre of mass (3) ([0]), its linear
  (3) and angular (3) velocity ([6], [7], of the centre of mass), world frame;
- grasp constants (``GRASP``, 36), per arm: the tool offset in the link frame, position (3)
  and rotation (9, row-major); the grasp frame in the object frame, position (3) and rotation
  (9, row-major); stiffness (6) and damping (6) along the grasp frame's axes;
- wall (``WALL``, 8): a point of the plane [m] (3), its outward unit normal (3), stiffness
  [N/m], damping [N s/m]; and the box's eight corners from its centre, body frame (8, 3).

The formulas are those tests/plants/test_plant_grasp.py and tests/plants/test_plant_contact.py write out
with numpy and scipy, and they hold the kernel to them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

OBJECT = 13
LINK = 16
GRASP = 36
WALL = 8
# substep_forces' output row per arm: the wrench on the object (6), the grasp point (3) and
# the tool point (3), world frame, and minus the wrench (6), which the arm's link takes.
FORCES = 18

# Within this of a half turn, SO(3)'s log takes the axis from the symmetric part of R.
_NEAR_HALF_TURN = 1e-3


@njit(cache=True, nogil=True)
def quaternion_matrix(q: np.ndarray, out: np.ndarray) -> None:
    """``out`` (3, 3) = the rotation of quaternion ``q`` = (x, y, z, w), as PyBullet's
    getMatrixFromQuaternion computes it."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    # Bullet's btMatrix3x3::setRotation, operation for operation: s = 2 / |q|^2 makes a
    # quaternion a rounding off unit length (PyBullet's are) a rotation all the same.
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    out[0, 0] = 1.0 - (yy + zz)
    out[0, 1] = xy - wz
    out[0, 2] = xz + wy
    out[1, 0] = xy + wz
    out[1, 1] = 1.0 - (xx + zz)
    out[1, 2] = yz - wx
    out[2, 0] = xz - wy
    out[2, 1] = yz + wx
    out[2, 2] = 1.0 - (xx + yy)


@njit(cache=True, nogil=True)
def log3(R: np.ndarray, out: np.ndarray) -> None:
    """``out`` (3) = the rotation vector (axis times angle [rad], angle in [0, pi]) of the
    rotation matrix ``R``: SO(3)'s log, as Pinocchio's log3."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)  # cos(theta)
    c = min(1.0, max(-1.0, c))
    v0, v1, v2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]  # 2 sin(theta) axis
    # atan2, not acos(c): acos loses half the digits near a half turn (and near zero).
    theta = math.atan2(0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2), c)
    if theta < 1e-4:
        k = 0.5 + theta * theta / 12.0  # theta / (2 sin theta), to O(theta^4)
        out[0], out[1], out[2] = k * v0, k * v1, k * v2
        return
    if theta < math.pi - _NEAR_HALF_TURN:
        k = 0.5 * theta / math.sin(theta)
        out[0], out[1], out[2] = k * v0, k * v1, k * v2
        return
    # Near a half turn sin(theta) -> 0: (R + R^T) / 2 - c 1 = (1 - c) a a^T gives the axis a
    # from its largest diagonal entry; the skew part's sign picks a against -a.
    d = 1.0 - c
    i = 0
    if R[1, 1] > R[i, i]:
        i = 1
    if R[2, 2] > R[i, i]:
        i = 2
    a = np.empty(3)
    a[i] = math.sqrt(max(0.0, (R[i, i] - c) / d))
    for j in range(3):
        if j != i:
            a[j] = 0.5 * (R[i, j] + R[j, i]) / (d * a[i])
    norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    sign = 1.0 if a[0] * v0 + a[1] * v1 + a[2] * v2 >= 0.0 else -1.0
    for j in range(3):
        out[j] = sign * theta * a[j] / norm


@njit(cache=True, nogil=True)
def tool_frame(
    link: np.ndarray,
    offset_position: np.ndarray,
    offset_rotation: np.ndarray,
    position: np.ndarray,
    rotation: np.ndarray,
    twist: np.ndarray,
) -> None:
    """The end-effector (tool) frame from one link row: ``position`` (3) = p_link + R_link
    offset_position, ``rotation`` (3, 3) = R_link offset_rotation, ``twist`` (6) = the link's
    centre-of-mass velocity moved to the tool point, v + w x (p - c), and w; world frame."""
    R_link = np.empty((3, 3))
    quaternion_matrix(link[3:7], R_link)
    for i in range(3):
        position[i] = link[i]
        for j in range(3):
            position[i] += R_link[i, j] * offset_position[j]
            s = 0.0
            for k in range(3):
                s += R_link[i, k] * offset_rotation[k, j]
            rotation[i, j] = s
    d0, d1, d2 = position[0] - link[7], position[1] - link[8], position[2] - link[9]
    w0, w1, w2 = link[13], link[14], link[15]
    twist[0] = link[10] + (w1 * d2 - w2 * d1)
    twist[1] = link[11] + (w2 * d0 - w0 * d2)
    twist[2] = link[12] + (w0 * d1 - w1 * d0)
    twist[3], twist[4], twist[5] = w0, w1, w2


@njit(cache=True, nogil=True)
def grasp_wrench(
    obj_position: np.ndarray,
    obj_rotation: np.ndarray,
    obj_twist: np.ndarray,
    ee_position: np.ndarray,
    ee_rotation: np.ndarray,
    ee_twist: np.ndarray,
    grasp_position: np.ndarray,
    grasp_rotation: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
    out: np.ndarray,
) -> None:
    """``out`` (6) = the wrench the end-effector applies on the object at the grasp point
    through the 6-DOF spring-damper: the grasp frame g = (p + R r_g, R R_g) moves with the
    object (velocity v + w x r); the end-effector's displacement, rotation vector (of
    R_ee R_g^T) and rates against it, in g's axes, times the per-axis stiffness and damping,
    back in world axes. Force [N], moment [N m]."""
    r = obj_rotation @ grasp_position
    g_rot = obj_rotation @ grasp_rotation
    errors = np.empty((4, 3))  # world: displacement, rotation vector, velocity, angular rate
    for i in range(3):
        errors[0, i] = ee_position[i] - obj_position[i] - r[i]
    log3(ee_rotation @ g_rot.T, errors[1])
    w0, w1, w2 = obj_twist[3], obj_twist[4], obj_twist[5]
    grasp_velocity = (
        obj_twist[0] + (w1 * r[2] - w2 * r[1]),
        obj_twist[1] + (w2 * r[0] - w0 * r[2]),
        obj_twist[2] + (w0 * r[1] - w1 * r[0]),
    )
    for i in range(3):
        errors[2, i] = ee_twist[i] - grasp_velocity[i]
        errors[3, i] = ee_twist[3 + i] - obj_twist[3 + i]
    local = errors @ g_rot  # row-wise g_rot^T e: the grasp frame's coordinates
    w_local = np.empty((2, 3))
    for i in range(3):
        w_local[0, i] = stiffness[i] * local[0, i] + damping[i] * local[2, i]
        w_local[1, i] = stiffness[3 + i] * local[1, i] + damping[3 + i] * local[3, i]
    world = w_local @ g_rot.T
    for i in range(3):
        out[i] = world[0, i]
        out[3 + i] = world[1, i]


@njit(cache=True, nogil=True)
def penalty_wrench(
    obj_position: np.ndarray,
    obj_rotation: np.ndarray,
    obj_twist: np.ndarray,
    corners: np.ndarray,
    wall: np.ndarray,
    out: np.ndarray,
) -> None:
    """``out`` (6) = the wall's penalty wrench on the box at its centre of mass: each corner
    inside the wall pushes with a quarter of k depth + b depth rate (a face is four corners)
    along the normal, never pulling. Force [N], moment [N m]."""
    n0, n1, n2 = wall[3], wall[4], wall[5]
    v0, v1, v2 = obj_twist[0], obj_twist[1], obj_twist[2]
    w0, w1, w2 = obj_twist[3], obj_twist[4], obj_twist[5]
    total = 0.0
    m0 = m1 = m2 = 0.0  # sum of magnitude_i r_i
    for c in range(corners.shape[0]):
        r = obj_rotation @ corners[c]
        depth = (
            (wall[0] - obj_position[0] - r[0]) * n0
            + (wall[1] - obj_position[1] - r[1]) * n1
            + (wall[2] - obj_position[2] - r[2]) * n2
        )
        if depth <= 0.0:
            continue
        # The corner's penetration rate, -(v + w x r) . n.
        rate = -(
            (v0 + w1 * r[2] - w2 * r[1]) * n0
            + (v1 + w2 * r[0] - w0 * r[2]) * n1
            + (v2 + w0 * r[1] - w1 * r[0]) * n2
        )
        magnitude = max(0.0, 0.25 * (wall[6] * depth + wall[7] * rate))
        total += magnitude
        m0 += magnitude * r[0]
        m1 += magnitude * r[1]
        m2 += magnitude * r[2]
    out[0], out[1], out[2] = total * n0, total * n1, total * n2
    out[3] = m1 * n2 - m2 * n1
    out[4] = m2 * n0 - m0 * n2
    out[5] = m0 * n1 - m1 * n0


@njit(cache=True, nogil=True)
def substep_forces(
    obj: np.ndarray,
    links: np.ndarray,
    grasps: np.ndarray,
    compliant: np.ndarray,
    corners: np.ndarray,
    wall: np.ndarray,
    forces: np.ndarray,
    contact: np.ndarray,
) -> None:
    """One physics step's forces: for each arm ``a`` with ``compliant[a]``, ``forces[a]`` =
    (the grasp wrench on the object (6), the grasp point (3), the tool point (3), minus the
    wrench (6)); ``contact`` (6) = the penalty wrench of ``wall`` (zeros if ``wall`` is
    empty). Rows as the module docstring lays them out."""
    R = np.empty((3, 3))
    quaternion_matrix(obj[3:7], R)
    position, twist = obj[0:3], obj[7:13]
    ee_position, ee_rotation, ee_twist = np.empty(3), np.empty((3, 3)), np.empty(6)
    for a in range(links.shape[0]):
        if not compliant[a]:
            continue
        g = grasps[a]
        tool_frame(links[a], g[0:3], g[3:12].reshape(3, 3), ee_position, ee_rotation, ee_twist)
        row = forces[a]
        grasp_wrench(
            position,
            R,
            twist,
            ee_position,
            ee_rotation,
            ee_twist,
            g[12:15],
            g[15:24].reshape(3, 3),
            g[24:30],
            g[30:36],
            row[0:6],
        )
        r = R @ g[12:15]
        for i in range(3):
            row[6 + i] = position[i] + r[i]
            row[9 + i] = ee_position[i]
        for i in range(6):
            row[12 + i] = -row[i]
    if wall.shape[0] == WALL:
        penalty_wrench(position, R, twist, corners, wall, contact)
    else:
        contact[:] = 0.0
