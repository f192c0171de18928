"""The control tick of :class:`~mic_controller.core.laws.CooperativeController`, compiled.

``laws.py`` is the reference: it states the equations (Eq. 9-21) in numpy, handles every
case and names every error. At 2 x 7 DOF it makes about 240 numpy and Python calls a tick,
and at half a microsecond each those calls, not the arithmetic, are the tick. This module
is the same arithmetic, in the same order, as one function compiled by numba
(:func:`tick`): the controller calls it once a tick, after the Pinocchio calls of each arm
(:meth:`ArmModel.pinocchio_terms`), and falls back to the reference for the tick when the
kernel says it cannot decide (its status):

- ``BAD_SHAPE``: an array of the wrong shape, or an index out of range (the reference names
  a measurement of the wrong shape; an arm's kernel constants it does not read);
- ``NONFINITE_INPUT``: a measurement or reference is not finite (the reference names it),
  or the momentum observer's state is not;
- ``DAMPING``: an arm's J H^-1 J^T needs the damped inverse (near a singularity), or is not
  positive definite -- the reference's eigen-decomposition path;
- ``HALF_TURN``: an orientation error within 0.02 rad of a half turn, where SO(3)'s log
  needs Pinocchio's special branch;
- ``IMPROPER_ROTATION``: the measured object rotation is not orthonormal to within
  ``ORTHONORMAL_TOLERANCE`` with determinant +1 (the body-frame distribution needs it; the
  reference solves Eq. 9 at the measured rotation, or names a matrix that is no rotation);
- ``NONFINITE_EFFORT``: the law produced a non-finite effort (the reference raises
  NonFiniteEffortError naming the arm);
- ``GRASP_CHANGED``: a grasp point is no longer the one the body-frame distribution was
  solved for (the reference solves it again).

What the kernel covers, the controller checks before calling it (see
``kernel_adapter.CompiledTick._compiled_step``): the grasp distribution solved once in the body
frame, an estimator without a low-pass filter that models the controller's own object (or
``exact``), float64 arrays of the right shapes. Of the estimator, the kernel computes Eq. 21
from an acceleration estimate (fd1's difference itself), or the momentum observer's update
(mode ``observer``, core.estimator), or takes the exact contact wrench.
tests/core/test_tick_kernel.py holds the kernel to the reference on every law, estimator
mode, squeeze, task-axis subset, tool offset and joint order.

Frames and units as in laws.py: world frame, twists (linear [m/s], angular [rad/s]),
wrenches (force [N], moment [N m]), errors desired minus measured.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
from numba import njit, types
from numba.core.typing import Signature

# The reference's thresholds, which the kernel applies as they are: damped_inverse damps
# below SINGULAR_RATIO; the body-frame distribution takes a rotation R with max |R R^T - 1|
# within ORTHONORMAL_TOLERANCE. Numba compiles them in as constants and its cache does not
# see a change to another file: compile_for checks them (see _frozen_constants).
from mic_controller.core.arm_model import SINGULAR_RATIO
from mic_controller.core.grasp import ORTHONORMAL_TOLERANCE

OK = 0
NONFINITE_INPUT = 1
DAMPING = 2
HALF_TURN = 3
NONFINITE_EFFORT = 4
IMPROPER_ROTATION = 5
BAD_SHAPE = 6
NOT_TYPED = 7  # set by the caller: arguments of types the kernel does not take
GRASP_CHANGED = 8

LAW_MIC = 0
LAW_OIC = 1
LAW_IMPEDANCE = 2

# The kernel's per-arm arguments, one tuple each, last and in this order.
PER_ARM = (
    "wrench_on_object",
    "r_com_to_grasp_body",
    "rotation_object_to_grasp",
    "q",
    "qdot",
    "pose",
    "jdot_qdot",
    "jacobian",
    "mass_matrix_inv",
    "bias",
    "arm_constants",
)

# Contact wrench F_c_hat: given (estimator mode exact), or Eq. 21 from the acceleration
# estimate x_hat'' given in ``accel_estimate``, or Eq. 21 with x_hat'' by Eq. 20's first form,
# (x' - x'_prev) / dt (estimator mode fd1): ``accel_estimate`` then holds x'_prev; or the
# momentum observer's r_k (estimator mode observer, core.estimator) from its state in
# ``observer`` and ``dt`` [s] since its last sample, or its start at this sample (p_0).
CONTACT_GIVEN = 0
CONTACT_EQ21 = 1
CONTACT_EQ21_FD1 = 2
CONTACT_OBSERVER = 3
CONTACT_OBSERVER_START = 4
# The observer state the kernel reads (estimator.ContactEstimator.observer_state): K_O
# [1/s], then p_0, S and r_{k-1}, 6 each.
OBSERVER_SIZE = 19

# SO(3) log: beyond this angle [rad] the reference (pin.log3) decides.
HALF_TURN_MARGIN = 0.02


# The float buffer's object level, 6 entries each (see Layout): e, e', a_obj, F_c_hat, w_req,
# and the acceleration estimate x_hat''; the momentum observer's new state (p_0, S, r: 18,
# written in the observer's modes only); the arms' rows from OBJECT.
OBJECT_ERROR = slice(0, 6)
OBJECT_ERROR_RATE = slice(6, 12)
ACCEL_COMMANDED = slice(12, 18)
CONTACT_WRENCH = slice(18, 24)
OBJECT_WRENCH = slice(24, 30)
ACCEL_ESTIMATE = slice(30, 36)
OBSERVER_STATE = slice(36, 54)
OBJECT = 54


class Layout:
    """Where each output lies in the kernel's float buffer, for arms with ``nvs`` joints.

    Object level, 6 entries each: e, e', a_obj, F_c_hat, w_req, the acceleration estimate
    x_hat'' the contact wrench was computed from (Eq. 21; zeros when it is given or
    observed); the momentum observer's new p_0, S and r (18, its modes only); then 6n
    each: F_e_req, F_e_int, the end-effector errors and their rates; then the efforts (sum of
    nv) saturated, then unsaturated, from ``efforts_at``. ``arms`` holds, for each arm, its
    slices of the saturated and of the unsaturated efforts in the float buffer and of the
    clipped-joint mask.
    ``kernel`` is :func:`tick` for this many arms, without numba's dispatcher (see
    :func:`compile_for`: the caller checks its arrays' dtypes and dimensions).
    """

    __slots__ = ("arms", "efforts_at", "kernel", "n", "nv_total", "nvs", "size")

    def __init__(self, nvs: list[int]) -> None:
        self.n = len(nvs)
        self.kernel = compile_for(self.n)
        self.nvs = list(nvs)
        self.nv_total = sum(nvs)
        ends = np.cumsum([0, *nvs]).tolist()
        saturated = self.efforts_at = OBJECT + 24 * self.n
        unsaturated = saturated + self.nv_total
        self.size = unsaturated + self.nv_total
        self.arms = [
            (
                slice(saturated + a, saturated + b),
                slice(unsaturated + a, unsaturated + b),
                slice(a, b),
            )
            for a, b in itertools.pairwise(ends)
        ]


@njit(cache=True)
def _mv(A: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """y = A x, in loops: for these sizes cheaper than a BLAS call. Like every helper here,
    it writes into an array it is given (the tick allocates its scratch once, see tick)."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        y[i] = acc


@njit(cache=True)
def _affine(A: np.ndarray, x: np.ndarray, b: np.ndarray, y: np.ndarray) -> None:
    """y = A x + b (y may be b)."""
    for i in range(A.shape[0]):
        acc = b[i]
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        y[i] = acc


@njit(cache=True)
def _feedback(
    K_d: np.ndarray, e_rate: np.ndarray, K_p: np.ndarray, e: np.ndarray, y: np.ndarray
) -> None:
    """y = k_d e' + k_p e (6-vectors, 6 x 6 gains)."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += K_d[i, j] * e_rate[j] + K_p[i, j] * e[j]
        y[i] = acc


@njit(cache=True)
def _mtv(A: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """y = A^T x."""
    y[:] = 0.0
    for i in range(A.shape[0]):
        xi = x[i]
        for j in range(A.shape[1]):
            y[j] += A[i, j] * xi


@njit(cache=True)
def _mm(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> None:
    """C = A B."""
    C[:, :] = 0.0
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                C[i, j] += a * B[k, j]


@njit(cache=True)
def _mmt(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> None:
    """C = A B^T."""
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[j, k]
            C[i, j] = acc


@njit(cache=True)
def _vector(work: np.ndarray, at: int, size: int) -> tuple[np.ndarray, int]:
    """The next ``size`` entries of the scratch ``work`` from ``at``, and where the ones
    after them start."""
    return work[at : at + size], at + size


@njit(cache=True)
def _matrix(work: np.ndarray, at: int, rows: int, cols: int) -> tuple[np.ndarray, int]:
    """The next rows x cols entries of the scratch ``work`` from ``at``, as a matrix, and
    where the ones after them start."""
    return work[at : at + rows * cols].reshape((rows, cols)), at + rows * cols


@njit(cache=True)
def _finite(x: np.ndarray) -> bool:
    for v in x.flat:  # noqa: SIM110 - a loop compiles to less than all() of a generator
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def _shapes_fit(  # type: ignore[no-untyped-def]
    out,
    mask_out,
    object_model,
    distribution,
    squeeze_body,
    impedances,
    position,
    rotation,
    twist,
    des_position,
    des_rotation,
    des_twist,
    des_accel,
    wrenches,
    contact_given,
    accel_estimate,
    observer,
    r_body,
    rotation_object_to_grasp,
    qs,
    qdots,
    poses,
    jdot_qdots,
    jacobians,
    mass_matrix_invs,
    biases,
    arm_constants,
):
    """Every measurement, reference, per-arm setting and output buffer has the shape the
    kernel indexes, and every index it takes from them is in range (numba does not check
    bounds): the arms' settings and buffers may be replaced between ticks."""
    n = len(qs)
    nv_total = 0
    for i in range(n):
        nv_total += qs[i].shape[0]
    if not (
        out.shape[0] == OBJECT + 24 * n + 2 * nv_total
        and mask_out.shape[0] == nv_total
        and distribution.shape[0] == 6 * n
        and distribution.shape[1] == 12 + 6 * n
        and (squeeze_body.shape[0] == 0 or squeeze_body.shape[0] == 6 * n)
        and object_model.shape[0] == 4 + n
        and object_model.shape[1] == 3
        and impedances.shape[0] == 6
        and impedances.shape[1] == 6
        and impedances.shape[2] == 6
    ):
        return False
    if not (
        position.shape[0] == 3
        and des_position.shape[0] == 3
        and rotation.shape[0] == 3
        and rotation.shape[1] == 3
        and des_rotation.shape[0] == 3
        and des_rotation.shape[1] == 3
        and twist.shape[0] == 6
        and des_twist.shape[0] == 6
        and des_accel.shape[0] == 6
        and contact_given.shape[0] == 6
        and accel_estimate.shape[0] == 6
        and observer.shape[0] == OBSERVER_SIZE
    ):
        return False
    for i in range(n):
        nv, R_og = qs[i].shape[0], rotation_object_to_grasp[i]
        if not (
            wrenches[i].shape[0] == 6
            and r_body[i].shape[0] == 3
            and R_og.shape[0] == 3
            and R_og.shape[1] == 3
            and qdots[i].shape[0] == nv
            and poses[i].shape[0] == 4
            and poses[i].shape[1] == 4
            and jdot_qdots[i].shape[0] == 6
            and jacobians[i].shape[0] == 6
            and jacobians[i].shape[1] == nv
            and mass_matrix_invs[i].shape[0] == nv
            and mass_matrix_invs[i].shape[1] == nv
            and biases[i].shape[0] == nv
            and _constants_fit(arm_constants[i], nv)
        ):
            return False
    return True


@njit(cache=True)
def _constants_layout(nv: int, m: int) -> tuple[int, int, int, int, int]:
    """Where an arm's constants (ArmModel.kernel_constants) hold what, for ``nv`` joints and
    ``m`` task axes, after the header (nv, m, posture stiffness and damping) and the joint
    indices at 4: the task axes, rest_q, the effort limits, the block means; and the length."""
    axes_at = 4 + nv
    rest_at = axes_at + m
    limits_at = rest_at + nv
    mean_at = limits_at + nv
    return axes_at, rest_at, limits_at, mean_at, mean_at + m * m


@njit(cache=True)
def _constants_fit(c: np.ndarray, nv: int) -> bool:
    """An arm's constants (ArmModel.kernel_constants) are laid out for ``nv`` joints, and
    their joint indices and task axes are whole numbers in range (NaN fails every test)."""
    if not (c.shape[0] >= 4 and c[0] == nv and 0 < c[1] <= 6 and c[1] == int(c[1])):
        return False
    axes_at, rest_at, _, _, size = _constants_layout(nv, int(c[1]))
    if c.shape[0] != size:
        return False
    for k in range(4, rest_at):  # the joint indices, then the task axes
        bound = nv if k < axes_at else 6
        if not (0 <= c[k] < bound and c[k] == int(c[k])):
            return False
    return True


@njit(cache=True)
def _proper(R: np.ndarray) -> bool:
    """R R^T = 1 to within ORTHONORMAL_TOLERANCE, and det R > 0 (laws._checked_object)."""
    for i in range(3):
        for j in range(3):
            g = R[i, 0] * R[j, 0] + R[i, 1] * R[j, 1] + R[i, 2] * R[j, 2]
            if not abs(g - (1.0 if i == j else 0.0)) <= ORTHONORMAL_TOLERANCE:
                return False
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return bool(det > 0.0)


@njit(cache=True)
def _log3_of_product(Ra: np.ndarray, Rb: np.ndarray, out: np.ndarray, at: int) -> bool:
    """out[at:at+3] = log3(Ra Rb^T), the rotation vector [rad]; False near a half turn."""
    trace = 0.0
    for i in range(3):
        trace += Ra[i, 0] * Rb[i, 0] + Ra[i, 1] * Rb[i, 1] + Ra[i, 2] * Rb[i, 2]
    c = min(1.0, max(-1.0, 0.5 * (trace - 1.0)))
    theta = math.acos(c)
    if theta > math.pi - HALF_TURN_MARGIN:
        return False
    # theta / sin(theta), by its series where the quotient loses digits
    t = 1.0 + theta * theta / 6.0 if theta < 1e-4 else theta / math.sin(theta)
    for k in range(3):  # the axial vector of D - D^T, D = Ra Rb^T: D[i, j] - D[j, i]
        i, j = (k + 2) % 3, (k + 1) % 3
        d_ij = Ra[i, 0] * Rb[j, 0] + Ra[i, 1] * Rb[j, 1] + Ra[i, 2] * Rb[j, 2]
        d_ji = Ra[j, 0] * Rb[i, 0] + Ra[j, 1] * Rb[i, 1] + Ra[j, 2] * Rb[i, 2]
        out[at + k] = 0.5 * t * (d_ij - d_ji)
    return True


@njit(cache=True)
def _is_range(c: np.ndarray, at: int, count: int, size: int) -> bool:
    """c[at : at + count] is 0, 1, ..., size - 1."""
    if count != size:
        return False
    for k in range(size):  # noqa: SIM110 - a loop compiles to less than all() of a generator
        if c[at + k] != k:
            return False
    return True


@njit(cache=True)
def _reordered(J, H_inv, h, c, nv):  # type: ignore[no-untyped-def]
    """J's columns, H^-1's rows and columns and h's entries in command order: joint a is
    Pinocchio's c[4 + a] (ArmModel.kernel_constants; whole numbers, checked by _shapes_fit)."""
    J_c = np.empty((6, nv))
    H_inv_c = np.empty((nv, nv))
    h_c = np.empty(nv)
    for a in range(nv):
        ia = int(c[4 + a])
        h_c[a] = h[ia]
        for row in range(6):
            J_c[row, a] = J[row, ia]
        for b in range(nv):
            H_inv_c[a, b] = H_inv[ia, int(c[4 + b])]
    return J_c, H_inv_c, h_c


@njit(cache=True)
def _rotate_triples(x: np.ndarray, R: np.ndarray, transpose: bool, y: np.ndarray) -> None:
    """y = every 3-vector of x turned by R (to the world: D x) or by R^T (to the body:
    D^T x); y may be x."""
    for k in range(x.shape[0] // 3):
        a, b, c = x[3 * k], x[3 * k + 1], x[3 * k + 2]
        for i in range(3):
            if transpose:
                y[3 * k + i] = R[0, i] * a + R[1, i] * b + R[2, i] * c
            else:
                y[3 * k + i] = R[i, 0] * a + R[i, 1] * b + R[i, 2] * c


@njit(cache=True)
def _observe(  # type: ignore[no-untyped-def]
    start,
    observer,
    dt,
    mass,
    twist,
    Iw0,
    Iw1,
    Iw2,
    wrenches,
    R,
    G_bT,
    F_o,
    F_e_meas,
    triples,
    net,
    state,
    F_c,
):
    """The momentum observer (core.estimator, mode observer, a gap in the samples longer than
    1 / K_O included): F_c = r_k and its new p_0, S,
    r into ``state`` (18), from ``observer`` (K_O, p_0, S, r_{k-1}), the momentum
    p = (m v, I_world w) (I_world w: Iw0-2) and G F_e,meas = B G_b D^T F_e,meas (Eq. 4b,
    into ``net``; F_e_meas and triples: scratch); at ``start``, p_0 = p, S = 0, r = 0. False
    where it cannot decide: a non-finite state, or ``dt`` not positive (cannot be: the
    estimator restarts when time does not advance)."""
    state[0], state[1], state[2] = mass * twist[0], mass * twist[1], mass * twist[2]
    state[3], state[4], state[5] = Iw0, Iw1, Iw2
    if start:
        state[6:] = 0.0
        F_c[:] = 0.0
        return True
    if not (dt > 0.0 and _finite(observer)):
        return False
    for i in range(len(wrenches)):
        F_e_meas[6 * i : 6 * i + 6] = wrenches[i]
    _rotate_triples(F_e_meas, R, True, triples)
    _mtv(G_bT, triples, net)
    _rotate_triples(net, R, False, net)
    K = observer[0]
    gap = not K * dt <= 1.0  # the mean contact wrench over the gap (core.estimator)
    for k in range(6):
        p0, p, r_prev = observer[1 + k], state[k], observer[13 + k]
        if gap:
            r = (p - p0 - observer[7 + k] - r_prev / K) / dt - (net[k] + F_o[k])
            integral = p - p0 - r / K
        else:
            integral = observer[7 + k] + (net[k] + F_o[k] + r_prev) * dt
            r = K * (p - p0 - integral)
        state[k], state[6 + k], state[12 + k] = p0, integral, r
        F_c[k] = r
    return True


@njit(cache=True)
def _cholesky_inverse(A: np.ndarray, L: np.ndarray, Li: np.ndarray, inverse: np.ndarray) -> bool:
    """inverse = A^-1 of a symmetric positive-definite A through A = L L^T (L and its
    inverse Li: scratch, of A's shape, lower triangles only); False if A is not."""
    m = A.shape[0]
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, m):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for j in range(m):  # L^-1, lower triangular
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, m):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Li[k, j]
            Li[i, j] = s / L[i, i]
    for i in range(m):  # A^-1 = L^-T L^-1, exactly symmetric
        for j in range(i, m):
            s = 0.0
            for k in range(j, m):
                s += Li[k, i] * Li[k, j]
            inverse[i, j] = s
            inverse[j, i] = s
    return True


@njit(cache=True)
def tick(  # type: ignore[no-untyped-def]  # noqa: PLR0911 - a status per reason to fall back
    out,
    mask_out,
    law,
    contact_mode,
    position,
    rotation,
    twist,
    des_position,
    des_rotation,
    des_twist,
    des_accel,
    contact_given,
    accel_estimate,
    dt,
    observer,
    mass,
    object_model,
    distribution,
    squeeze_body,
    impedances,
    # per arm, a tuple each (PER_ARM, in this order)
    wrenches,
    r_body,
    rotation_object_to_grasp,
    qs,
    qdots,
    poses,
    jdot_qdots,
    jacobians,
    mass_matrix_invs,
    biases,
    arm_constants,
):
    """One control tick into ``out`` (see :class:`Layout`) and ``mask_out`` (which joints
    clipped); returns a status (OK or why the reference must decide).

    ``contact_mode`` (CONTACT_*) says what ``contact_given`` (F_c_hat, CONTACT_GIVEN) and
    ``accel_estimate`` (x_hat'', or the previous twist for CONTACT_EQ21_FD1, with ``dt`` [s]
    since it) hold; ``observer`` (OBSERVER_SIZE) is the momentum observer's state
    (CONTACT_OBSERVER, with ``dt`` [s] since its last sample; read in that mode only). The
    object: its mass [kg] and ``object_model`` ((4 + n) x 3): gravity [m/s^2], the
    body-frame inertia [kg m^2], then the grasp points r_com_to_grasp_body [m]
    the grasp distribution was solved for; ``distribution`` (6n x (12 + 6n)): G_b^T, G#_b and
    (1 - G#_b G_b) of the body-frame grasp distribution side by side; ``squeeze_body`` (6n):
    F_int in the body frame, empty for none; ``impedances`` (6 x 6 x 6): the object's M_des^-1,
    k_d, k_p, then the end-effectors'. Per arm (tuples, PER_ARM): the wrist wrench, the grasp
    (r_com_to_grasp_body [m], rotation_object_to_grasp), q, q' (command order), the
    end-effector pose (4 x 4), J' q' (6), J (6 x nv), H^-1 and h as Pinocchio gives them (its
    joint order), and the arm's settings as ArmModel.kernel_constants packs them: nv, the
    number m of task axes, posture stiffness and damping, the Pinocchio index of each
    command-order joint, the task axes, rest posture, the effort limits (a non-positive one:
    no limit) and the block-mean operator of damped_inverse. The object's constants: see
    :func:`pack_constants`.
    """
    n = len(qs)
    if not _shapes_fit(
        out,
        mask_out,
        object_model,
        distribution,
        squeeze_body,
        impedances,
        position,
        rotation,
        twist,
        des_position,
        des_rotation,
        des_twist,
        des_accel,
        wrenches,
        contact_given,
        accel_estimate,
        observer,
        r_body,
        rotation_object_to_grasp,
        qs,
        qdots,
        poses,
        jdot_qdots,
        jacobians,
        mass_matrix_invs,
        biases,
        arm_constants,
    ):
        return BAD_SHAPE
    if not (
        _finite(position)
        and _finite(rotation)
        and _finite(twist)
        and _finite(des_position)
        and _finite(des_rotation)
        and _finite(des_twist)
        and _finite(des_accel)
        and _finite(contact_given)
        and _finite(accel_estimate)
    ):
        return NONFINITE_INPUT
    if not _proper(rotation):
        return IMPROPER_ROTATION
    for i in range(n):
        if not (_finite(wrenches[i]) and _finite(qs[i]) and _finite(qdots[i])):
            return NONFINITE_INPUT
    for i in range(n):  # the grasps may be edited or replaced at any time
        rb, solved_for = r_body[i], object_model[4 + i]
        if not (rb[0] == solved_for[0] and rb[1] == solved_for[1] and rb[2] == solved_for[2]):
            return GRASP_CHANGED
    R = rotation
    w0, w1, w2 = twist[3], twist[4], twist[5]
    obj_m_des_inv, obj_k_d, obj_k_p = impedances[0], impedances[1], impedances[2]
    ee_m_des_inv, ee_k_d, ee_k_p = impedances[3], impedances[4], impedances[5]
    G_bT, G_pinv_b, null_b = distribution[:, :6], distribution[:, 6:12], distribution[:, 12:]

    # The tick's scratch, allocated once (a new array for every intermediate was 58
    # allocations a tick): the object level's, then one arm's, reused arm after arm.
    nv_total, arm_size = 0, 0
    for i in range(n):
        nv, m = qs[i].shape[0], int(arm_constants[i][1])
        nv_total += nv
        arm_size = max(arm_size, m * nv + 4 * m * m + 6 * m + 2 * nv + 36)
    work = np.empty(84 + 18 * n + arm_size)
    M, w_at = _matrix(work, 0, 6, 6)
    I_w, w_at = _matrix(work, w_at, 3, 3)
    R_I, w_at = _matrix(work, w_at, 3, 3)
    F_w, w_at = _vector(work, w_at, 6)
    F_o, w_at = _vector(work, w_at, 6)
    net, w_at = _vector(work, w_at, 6)
    feedback, w_at = _vector(work, w_at, 6)
    compliance, w_at = _vector(work, w_at, 6)
    F_e_meas, w_at = _vector(work, w_at, 6 * n)
    triples, w_at = _vector(work, w_at, 6 * n)
    body, w_at = _vector(work, w_at, 6 * n)
    arm_work = w_at

    # M, F_w, F_o (Eq. 4a): I_world = R I_body R^T.
    _mm(R, object_model[1:4], R_I)
    _mmt(R_I, R, I_w)
    M[:, :] = 0.0
    for i in range(3):
        M[i, i] = mass
        for j in range(3):
            M[3 + i, 3 + j] = I_w[i, j]
    Iw0 = I_w[0, 0] * w0 + I_w[0, 1] * w1 + I_w[0, 2] * w2
    Iw1 = I_w[1, 0] * w0 + I_w[1, 1] * w1 + I_w[1, 2] * w2
    Iw2 = I_w[2, 0] * w0 + I_w[2, 1] * w1 + I_w[2, 2] * w2
    F_w[:3] = 0.0
    F_w[3] = w1 * Iw2 - w2 * Iw1
    F_w[4] = w2 * Iw0 - w0 * Iw2
    F_w[5] = w0 * Iw1 - w1 * Iw0
    F_o[3:] = 0.0
    for i in range(3):
        F_o[i] = mass * object_model[0, i]

    # Contact wrench: given, or Eq. 21 with G F_e,meas = B G_b D^T F_e,meas (Eq. 4b), or the
    # momentum observer with that G F_e,meas.
    accel, F_c = out[ACCEL_ESTIMATE], out[CONTACT_WRENCH]
    if contact_mode == CONTACT_GIVEN:
        accel[:] = 0.0
        F_c[:] = contact_given
    elif contact_mode >= CONTACT_OBSERVER:  # CONTACT_OBSERVER or CONTACT_OBSERVER_START
        if not _observe(
            contact_mode == CONTACT_OBSERVER_START,
            observer,
            dt,
            mass,
            twist,
            Iw0,
            Iw1,
            Iw2,
            wrenches,
            R,
            G_bT,
            F_o,
            F_e_meas,
            triples,
            net,
            out[OBSERVER_STATE],
            F_c,
        ):
            return NONFINITE_INPUT
        accel[:] = 0.0
    else:
        if contact_mode == CONTACT_EQ21_FD1:  # Eq. 20, first form (estimator fd1)
            if not dt > 0.0:  # cannot be: the estimator restarts when time does not advance
                return NONFINITE_INPUT
            for k in range(6):
                accel[k] = (twist[k] - accel_estimate[k]) / dt
        else:
            accel[:] = accel_estimate
        for i in range(n):
            F_e_meas[6 * i : 6 * i + 6] = wrenches[i]
        _rotate_triples(F_e_meas, R, True, triples)
        _mtv(G_bT, triples, net)
        _rotate_triples(net, R, False, net)
        _mv(M, accel, F_c)
        for k in range(6):
            F_c[k] += F_w[k] - F_o[k] - net[k]

    # Object level (Eq. 5, 10-12), into out (see Layout).
    e, e_rate = out[OBJECT_ERROR], out[OBJECT_ERROR_RATE]
    a_obj, w_req = out[ACCEL_COMMANDED], out[OBJECT_WRENCH]
    for k in range(3):
        e[k] = des_position[k] - position[k]
    if not _log3_of_product(des_rotation, R, e, 3):
        return HALF_TURN
    for k in range(6):
        e_rate[k] = des_twist[k] - twist[k]
    _feedback(obj_k_d, e_rate, obj_k_p, e, feedback)
    for k in range(6):
        feedback[k] += F_c[k]
    _affine(obj_m_des_inv, feedback, des_accel, a_obj)  # Eq. 19
    # The braces of Eq. 10 (the impedance baseline shares only the weight).
    if law == LAW_IMPEDANCE:
        for k in range(6):
            w_req[k] = -F_o[k]
    else:
        _mv(M, a_obj, w_req)
        for k in range(6):
            w_req[k] += F_w[k] - F_c[k] - F_o[k]
    F_e_req = out[OBJECT : OBJECT + 6 * n]
    _rotate_triples(w_req, R, True, net)  # Eq. 11
    _mv(G_pinv_b, net, body)
    _rotate_triples(body, R, False, F_e_req)
    F_e_int = out[OBJECT + 6 * n : OBJECT + 12 * n]
    F_e_int[:] = 0.0
    if squeeze_body.shape[0] > 0:  # the squeeze lines turn with the body (Eq. 11):
        # (1 - G# G) D F_int,body = D (1 - G#_b G_b) D^T D F_int,body = D (1 - G#_b G_b) F_int,body
        _mv(null_b, squeeze_body, body)
        _rotate_triples(body, R, False, F_e_int)
        for k in range(6 * n):
            F_e_req[k] += F_e_int[k]
    ee_error = out[OBJECT + 12 * n : OBJECT + 18 * n]
    ee_error_rate = out[OBJECT + 18 * n : OBJECT + 24 * n]
    efforts_at = OBJECT + 24 * n
    raw_at = efforts_at + nv_total

    _mv(ee_m_des_inv, F_c, compliance)  # Eq. 15b: the end-effector impedance's M_des^-1 F_c_hat
    Rd = des_rotation
    dv0, dv1, dv2 = des_twist[0], des_twist[1], des_twist[2]
    dw0, dw1, dw2 = des_twist[3], des_twist[4], des_twist[5]
    joint_at = 0
    for i in range(n):
        q, qdot, pose, c = qs[i], qdots[i], poses[i], arm_constants[i]
        nv, m = q.shape[0], int(c[1])
        axes_at, rest_at, limits_at, mean_at, _ = _constants_layout(nv, m)
        JH_inv, w_at = _matrix(work, arm_work, m, nv)
        A, w_at = _matrix(work, w_at, m, m)
        task_inertia, w_at = _matrix(work, w_at, m, m)
        L, w_at = _matrix(work, w_at, m, m)
        L_inv, w_at = _matrix(work, w_at, m, m)
        ee_rotation_des, w_at = _matrix(work, w_at, 3, 3)
        bias, w_at = _vector(work, w_at, m)
        task_bias, w_at = _vector(work, w_at, m)
        Q, w_at = _vector(work, w_at, m)
        a_t, w_at = _vector(work, w_at, m)
        JH_inv_tau0, w_at = _vector(work, w_at, m)
        Q_null, w_at = _vector(work, w_at, m)
        tau0, w_at = _vector(work, w_at, nv)
        tau, w_at = _vector(work, w_at, nv)
        ee_twist, w_at = _vector(work, w_at, 6)
        a_ee, w_at = _vector(work, w_at, 6)
        accel_des, w_at = _vector(work, w_at, 6)
        ee_feedback, w_at = _vector(work, w_at, 6)
        r, w_at = _vector(work, w_at, 3)
        # Command order and task rows (ArmModel.compute); Pinocchio's own arrays where they
        # are in that order already.
        J, H_inv, h = jacobians[i], mass_matrix_invs[i], biases[i]
        if not _is_range(c, 4, nv, nv):
            J, H_inv, h = _reordered(J, H_inv, h, c, nv)
        all_axes = _is_range(c, axes_at, m, 6)
        J_t, jdot_t = J, jdot_qdots[i]
        if not all_axes:
            J_t = np.empty((m, nv))
            jdot_t = np.empty(m)
            for k in range(m):
                axis = int(c[axes_at + k])
                J_t[k] = J[axis]
                jdot_t[k] = jdot_qdots[i][axis]
        _mm(J_t, H_inv, JH_inv)  # J H^-1
        _mmt(JH_inv, J_t, A)  # J H^-1 J^T
        if not _cholesky_inverse(A, L, L_inv, task_inertia):  # H~ (Eq. 2), undamped
            return DAMPING
        # trace(D A^-1) >= 1 / s_min (arm_model._damped_inverse), D = P diag(A): P the
        # block-mean operator, m x m by rows in the constants
        bound = 0.0
        for k in range(m):
            mean = 0.0
            for j in range(m):
                mean += c[mean_at + m * k + j] * A[j, j]
            bound += mean * task_inertia[k, k]
        if not SINGULAR_RATIO * bound < 1.0:
            return DAMPING
        _mv(JH_inv, h, bias)
        for k in range(m):
            bias[k] -= jdot_t[k]
        _mv(task_inertia, bias, task_bias)  # C~ = H~ (J H^-1 h - J' q'), Eq. 2

        # The end-effector's share of the desired motion (Eq. 16) and its error.
        rb = r_body[i]
        p0 = Rd[0, 0] * rb[0] + Rd[0, 1] * rb[1] + Rd[0, 2] * rb[2]  # R_des r_b
        p1 = Rd[1, 0] * rb[0] + Rd[1, 1] * rb[1] + Rd[1, 2] * rb[2]
        p2 = Rd[2, 0] * rb[0] + Rd[2, 1] * rb[1] + Rd[2, 2] * rb[2]
        at = 6 * i
        ee_error[at] = des_position[0] + p0 - pose[0, 3]
        ee_error[at + 1] = des_position[1] + p1 - pose[1, 3]
        ee_error[at + 2] = des_position[2] + p2 - pose[2, 3]
        _mm(Rd, rotation_object_to_grasp[i], ee_rotation_des)
        if not _log3_of_product(ee_rotation_des, pose[:3, :3], ee_error, at + 3):
            return HALF_TURN
        _mv(J, qdot, ee_twist)
        ee_error_rate[at] = dv0 + (dw1 * p2 - dw2 * p1) - ee_twist[0]
        ee_error_rate[at + 1] = dv1 + (dw2 * p0 - dw0 * p2) - ee_twist[1]
        ee_error_rate[at + 2] = dv2 + (dw0 * p1 - dw1 * p0) - ee_twist[2]
        ee_error_rate[at + 3] = dw0 - ee_twist[3]
        ee_error_rate[at + 4] = dw1 - ee_twist[4]
        ee_error_rate[at + 5] = dw2 - ee_twist[5]

        # The motion part Q_m(i): where the laws differ (laws.py, module docstring).
        if law == LAW_OIC:  # a_obj at the grasp point, measured object state
            _mv(R, rb, r)
            _point_acceleration(a_obj, w0, w1, w2, r[0], r[1], r[2], a_ee)
        else:
            e_i, e_rate_i = ee_error[at : at + 6], ee_error_rate[at : at + 6]
            _point_acceleration(des_accel, dw0, dw1, dw2, p0, p1, p2, accel_des)
            _feedback(ee_k_d, e_rate_i, ee_k_p, e_i, ee_feedback)
            _affine(ee_m_des_inv, ee_feedback, accel_des, a_ee)
            if law == LAW_MIC:  # T(r_i) M_des^-1 F_c_hat (Eq. 15b)
                _mv(R, rb, r)
                a_ee[0] += compliance[0] - (r[1] * compliance[5] - r[2] * compliance[4])
                a_ee[1] += compliance[1] - (r[2] * compliance[3] - r[0] * compliance[5])
                a_ee[2] += compliance[2] - (r[0] * compliance[4] - r[1] * compliance[3])
                for k in range(3, 6):
                    a_ee[k] += compliance[k]
        for k in range(m):
            a_t[k] = a_ee[int(c[axes_at + k])]
        _affine(task_inertia, a_t, task_bias, Q)  # Q_m = H~ x~_cmd'' + C~ ...
        for k in range(m):
            Q[k] += F_e_req[at + int(c[axes_at + k])]  # ... + Q_f(i) (Eq. 12)

        # tau = J^T Q (+ the posture torque in the dynamically consistent null space).
        stiffness, damping = c[2], c[3]
        if nv > m and (stiffness > 0.0 or damping > 0.0):
            for a in range(nv):
                tau0[a] = stiffness * (c[rest_at + a] - q[a]) - damping * qdot[a]
            _mv(JH_inv, tau0, JH_inv_tau0)
            _mv(task_inertia, JH_inv_tau0, Q_null)  # Jbar^T tau_0
            for k in range(m):
                Q[k] -= Q_null[k]
            _mtv(J_t, Q, tau)
            for a in range(nv):
                tau[a] += tau0[a]
        else:
            _mtv(J_t, Q, tau)
        if not _finite(tau):
            return NONFINITE_EFFORT
        for a in range(nv):
            value = tau[a]
            limit = c[limits_at + a]
            # saturation.clip_bounds: no bound where a joint has no limit (non-positive, NaN)
            bound_a = limit if limit > 0.0 else math.inf
            out[raw_at + joint_at + a] = value
            out[efforts_at + joint_at + a] = min(max(value, -bound_a), bound_a)
            mask_out[joint_at + a] = abs(value) > bound_a
        joint_at += nv
    return OK


@njit(cache=True)
def _point_acceleration(accel, w0, w1, w2, r0, r1, r2, y):  # type: ignore[no-untyped-def]
    """y = (a + alpha x r + w x (w x r), alpha): trajectory.grasp_point_acceleration."""
    a0, a1, a2, b0, b1, b2 = accel[0], accel[1], accel[2], accel[3], accel[4], accel[5]
    c0, c1, c2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0
    y[0] = a0 + (b1 * r2 - b2 * r1) + (w1 * c2 - w2 * c1)
    y[1] = a1 + (b2 * r0 - b0 * r2) + (w2 * c0 - w0 * c2)
    y[2] = a2 + (b0 * r1 - b1 * r0) + (w0 * c1 - w1 * c0)
    y[3], y[4], y[5] = b0, b1, b2


_F1 = types.Array(types.float64, 1, "A")
_F2 = types.Array(types.float64, 2, "A")
_F3 = types.Array(types.float64, 3, "A")
_B1 = types.Array(types.boolean, 1, "A")


def signature(n_arms: int) -> Signature:
    """The kernel's one signature for ``n_arms`` arms: every array float64 (bool for the
    mask) of any layout, writable and aligned. Numba's dispatcher converts C- and F-ordered
    arrays to it, so one compilation serves every caller. The entry point the controller
    calls (:func:`compile_for`) also takes read-only and unaligned arrays as they are: the
    kernel writes only ``out`` and ``mask_out``, and x86-64 and AArch64 load an unaligned
    float64 correctly."""
    arms_f1, arms_f2 = types.UniTuple(_F1, n_arms), types.UniTuple(_F2, n_arms)
    i64, f64 = types.int64, types.float64
    return i64(
        _F1, _B1, i64, i64,  # out, mask_out, law, contact_mode
        _F1, _F2, _F1, _F1, _F2, _F1, _F1,  # object and desired motion
        _F1, _F1, f64, _F1,  # contact_given, accel_estimate, dt, observer
        f64, _F2, _F2, _F1,  # mass, object_model, distribution, squeeze_body
        _F3,  # impedances
        arms_f1, arms_f1, arms_f2,  # wrenches, r_body, rotation_object_to_grasp
        arms_f1, arms_f1, arms_f2, arms_f1, arms_f2, arms_f2, arms_f1,  # q .. h
        arms_f1,  # arm_constants
    )  # fmt: skip


_compiled: dict[int, Callable[..., int]] = {}


@njit(cache=True)
def _frozen_constants() -> tuple[float, float]:
    """The thresholds this module imports, as numba compiled them in: cached with the tick,
    and like it not compiled again when only arm_model.py or grasp.py changes."""
    return SINGULAR_RATIO, ORTHONORMAL_TOLERANCE


def compile_for(n_arms: int) -> Callable[..., int]:
    """Compile :func:`tick` for ``n_arms`` arms, or load it from numba's cache (seconds the
    first time on a machine, then about 0.1 s): done when a controller is built, so that no
    tick waits for the compiler. Afterwards :func:`tick` takes no other argument types (a
    call with others raises TypeError: the caller falls back to the reference).

    Returns the compiled code's entry point, which a tick calls without numba's dispatcher:
    the dispatcher types every argument and picks the signature, ~4 us a tick for these 30
    arguments (9 us after 1 ms asleep), twice what the kernel's arithmetic costs. The entry
    point only unboxes: it refuses a non-array or an array of another item size (TypeError),
    but reads any other array as the signature says -- an int64 or big-endian array as
    float64, and one of more dimensions past the end of its own descriptor. The caller
    checks that every array it did not make is native float64 with the signature's number
    of dimensions (shapes and values the kernel checks).

    Raises RuntimeError if numba's cache holds the kernel compiled with other thresholds
    than the ones it imports (numba's cache sees changes to this file only)."""
    entry = _compiled.get(n_arms)
    if entry is None:
        if _frozen_constants() != (SINGULAR_RATIO, ORTHONORMAL_TOLERANCE):
            raise RuntimeError(
                "numba's cache of core/tick_kernel.py holds thresholds "
                f"{_frozen_constants()} other than arm_model.SINGULAR_RATIO and "
                f"grasp.ORTHONORMAL_TOLERANCE {(SINGULAR_RATIO, ORTHONORMAL_TOLERANCE)}: "
                "delete its files (tick_kernel.*.nbi, .nbc: in core/__pycache__, or under "
                "NUMBA_CACHE_DIR if set)"
            )
        sig = signature(n_arms)
        tick.disable_compile(False)
        try:
            tick.compile(sig)
        finally:
            tick.disable_compile(True)
        entry = _compiled[n_arms] = tick.overloads[sig.args].entry_point  # type: ignore[attr-defined]
    return entry


def pack_constants(
    obj_gravity: np.ndarray,
    obj_inertia_body: np.ndarray,
    r_body: np.ndarray,
    G_b: np.ndarray,
    G_pinv_b: np.ndarray,
    null_projector_b: np.ndarray,
    impedances: list[np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's ``object_model``, ``distribution`` and ``impedances`` (see :func:`tick`):
    three arrays instead of twelve, for a controller to keep while its object, grasp
    distribution and gains stay the same objects. ``r_body`` (n x 3) [m]: the grasp points
    the distribution G_b was solved for."""
    object_model = np.vstack([obj_gravity.reshape(1, 3), obj_inertia_body, r_body])
    distribution = np.hstack([G_b.T, G_pinv_b, null_projector_b])
    return object_model, distribution, np.stack(impedances)
