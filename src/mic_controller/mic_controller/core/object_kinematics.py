"""The object's state from the arms' kinematics, for rigid grasps: no object tracker needed.

A rigidly held object moves with every end-effector that holds it. Grasp i (Grasp: the grasp
point r_b(i) [m] from the centre of mass in the body frame, and R_og(i), the end-effector
frame relative to the object frame) ties the end-effector's pose and twist, from forward
kinematics at the measured q, q', to the object's (Eq. 16 of the paper, trajectory.
grasp_point_motion), world frame, r(i) = R r_b(i):

    p_ee(i) = p + R r_b(i),   R_ee(i) = R R_og(i),   v_ee(i) = v + w x r(i),   w_ee(i) = w

where p [m] is the centre of mass, R the object's rotation (world from body), and (v, w) its
twist as :class:`~.controller_types.ObjectState` defines it: the linear velocity of the centre
of mass [m/s] and the angular velocity [rad/s], both world frame.

One arm alone gives the object's state exactly (the relations solved for it):

    R(i) = R_ee(i) R_og(i)^T,  p(i) = p_ee(i) - R(i) r_b(i),
    w(i) = w_ee(i),            v(i) = v_ee(i) - w(i) x R(i) r_b(i).

With several arms the relations are overdetermined, and the arms never agree exactly: each
arm's kinematic model (link lengths, joint offsets, base placement) is off by a little, its
joint sensors are noisy, and a real grasp gives a little. Rather than trust one arm, the state
is the weighted least-squares fit of all the relations, with weights alpha(i) > 0 (normalised
to sum to 1; default: equal, the arms taken as equally reliable; give an arm whose encoders or
calibration are worse a smaller weight, ideally in proportion to the inverse of its error
variance). In this order:

- rotation, the chordal mean: R = argmin sum alpha(i) |R - R(i)|_F^2 over SO(3), the
  projection of M = sum alpha(i) R(i) onto SO(3): with M = U S V^T (SVD),
  R = U diag(1, 1, det(U V^T)) V^T (computed as M's polar factor by Newton's iteration where
  the arms roughly agree, see _project_to_rotation: the same matrix, cheaper);
- position, given that rotation: p = argmin sum alpha(i) |p_ee(i) - p - R r_b(i)|^2
  = sum alpha(i) (p_ee(i) - R r_b(i)). (Two arms holding opposite faces, r_b(2) = -r_b(1):
  the midpoint of the grasp points, whatever the rotation.)
- twist, with r(i) = R r_b(i) at that rotation:
      (v, w) = argmin sum alpha(i) (|v_ee(i) - v - w x r(i)|^2 / l^2 + |w_ee(i) - w|^2).
  Setting the gradient to zero, with the weighted means r_bar, v_bar, w_bar of r(i), v_ee(i),
  w_ee(i) and d(i) = r(i) - r_bar (the grasp points about their weighted centroid):
      v = v_bar + r_bar x w,
      (1 + P / l^2) w = w_bar + sum alpha(i) d(i) x (v_ee(i) - v_bar) / l^2,
      P = sum alpha(i) (|d(i)|^2 1 - d(i) d(i)^T)   (positive semidefinite, 3 x 3),
  so the system is positive definite for any number of arms: the angular velocities' mean,
  corrected by the grasp points' velocities relative to each other (the rigid-body relation
  v_ee(i) - v_bar = w x d(i)); one arm gets its own (v(i), w(i)) back. l [m] weighs a linear
  velocity error against an angular one: the ratio of an arm's end-effector linear to angular
  velocity error when its joint velocity errors are alike and independent,
  sqrt(tr J_v J_v^T / tr J_w J_w^T) -- 0.42 m for the iiwa holding dual_arm_box's box,
  hence the default 0.5 m (DEFAULT_LENGTH_SCALE_M).

Before fusing, the arms' own estimates (above: each with its own rotation) are compared
pairwise; arms that disagree by more than a tolerance (:class:`DisagreementTolerance`) mean
that the grasps are not rigid as given, an arm is not holding, or a model is wrong, and the
state is refused: :class:`ArmsDisagreeError` (a ValueError) names the worst pair of arms and
the disagreement for each quantity beyond its tolerance, in one line.

Inputs: :func:`fuse_object_state` takes plain arrays. :func:`object_state_from_arms` takes one
end-effector state per arm, anything with ``position``, ``rotation`` and ``twist``
(:class:`EndEffectorKinematics`), so that it reuses the forward kinematics a tick computes
anyway: the :class:`~.arm_model.ArmTerms` that ``ArmModel.compute`` returns -- what the numpy
tick (``CooperativeController._reference_step``) computes for each arm -- or an
:class:`EndEffectorState` from the ``ArmModel.pinocchio_terms`` rows that the compiled tick
(``CompiledTick._compiled_step``) computes for each arm
(:func:`end_effector_state_from_pinocchio`: the pose and J q'). Both compute those terms after
the object state is needed (it is the tick's input), so reusing them means computing them
first, then this, then the law; where no tick has computed them, :func:`end_effector_state`
is forward kinematics alone (10 us an arm; ArmModel.compute: 25 us). The fit costs about
80 us for two arms, in Python floats (numpy's per-call overhead: several times that).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from mic_controller.core.arm_model import ArmModel
from mic_controller.core.controller_types import Grasp, ObjectState
from mic_controller.core.validation import FloatArray, as_finite_array, as_positive

# l [m]: a linear velocity error of l times an angular one weighs the same (module docstring).
DEFAULT_LENGTH_SCALE_M = 0.5
# An end-effector or grasp rotation farther than this from orthonormal (max |R R^T - 1|) is
# refused: not a rotation.
ROTATION_TOLERANCE = 1e-6
# The chordal mean's projection onto SO(3) (_project_to_rotation): by Newton's iteration where
# det M exceeds this (M not near singular: the arms roughly agree), in at most that many steps.
POLAR_NEWTON_MIN_DET = 0.1
POLAR_NEWTON_STEPS = 20
_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class DisagreementTolerance:
    """The largest disagreement between two arms' estimates of the object's state accepted.

    position_m [m] of the centre of mass, rotation_rad [rad] (the angle of R(i) R(j)^T),
    linear_velocity_m_s [m/s] of the centre of mass, angular_velocity_rad_s [rad/s]. The
    defaults are about ten times the largest that dual_arm_box_rigid's two iiwa show over a
    MIC run with issue #26's middle sensor noise (joints 1e-4 rad, 1e-3 rad/s), the impact
    into the wall included: 0.61 mm, 0.96 mrad, 5.6 mm/s, 10 mrad/s. A grasp a centimetre or
    a degree off what the scenario says is refused; the velocity tolerances scale with the
    joint velocity noise (ten times the noise, ten times the disagreement): raise them for
    noisier sensors.
    """

    position_m: float = 0.005
    rotation_rad: float = 0.01
    linear_velocity_m_s: float = 0.05
    angular_velocity_rad_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("position_m", "rotation_rad", "linear_velocity_m_s", "angular_velocity_rad_s"):
            as_positive(name, getattr(self, name))


DEFAULT_TOLERANCE = DisagreementTolerance()


@dataclass(frozen=True)
class Disagreement:
    """The largest pairwise disagreement between the arms' own estimates, per quantity (0 for
    one arm), and the pair of arms (their names) it is between."""

    position_m: float
    position_arms: tuple[str, str] | None
    rotation_rad: float
    rotation_arms: tuple[str, str] | None
    linear_velocity_m_s: float
    linear_velocity_arms: tuple[str, str] | None
    angular_velocity_rad_s: float
    angular_velocity_arms: tuple[str, str] | None

    def beyond(self, tolerance: DisagreementTolerance) -> list[str]:
        """A phrase per quantity beyond ``tolerance``: "position: left vs right 0.012 m > 0.005 m"."""
        rows = (
            ("position", self.position_m, self.position_arms, tolerance.position_m, "m"),
            ("rotation", self.rotation_rad, self.rotation_arms, tolerance.rotation_rad, "rad"),
            (
                "linear velocity",
                self.linear_velocity_m_s,
                self.linear_velocity_arms,
                tolerance.linear_velocity_m_s,
                "m/s",
            ),
            (
                "angular velocity",
                self.angular_velocity_rad_s,
                self.angular_velocity_arms,
                tolerance.angular_velocity_rad_s,
                "rad/s",
            ),
        )
        return [
            f"{what}: {arms[0]} vs {arms[1]} {value:.4g} {unit} > {limit:g} {unit}"
            for what, value, arms, limit, unit in rows
            if arms is not None and not value <= limit
        ]


# One arm: nothing to disagree with.
_AGREED = Disagreement(0.0, None, 0.0, None, 0.0, None, 0.0, None)


class ArmsDisagreeError(ValueError):
    """The arms' kinematics disagree on the object's state beyond the tolerance: the grasps are
    not rigid as given, an arm is not holding, or a kinematic model is wrong. ``disagreement``
    holds the figures, ``tolerance`` what was exceeded."""

    def __init__(self, disagreement: Disagreement, tolerance: DisagreementTolerance) -> None:
        self.disagreement = disagreement
        self.tolerance = tolerance
        super().__init__(
            "object state from the arms' kinematics: the arms disagree beyond tolerance "
            "(are the grasps rigid and where the scenario says?): "
            + "; ".join(disagreement.beyond(tolerance))
        )


@dataclass(frozen=True)
class ObjectKinematicsEstimate:
    """The fused object state and what it was fused from.

    ``state``: centre of mass [m], rotation (world from body), twist (linear velocity of the
    centre of mass [m/s], angular velocity [rad/s]), world frame. ``per_arm_position`` (n, 3),
    ``per_arm_rotation`` (n, 3, 3), ``per_arm_twist`` (n, 6): each arm's own estimate (the
    relations solved for that arm alone). ``disagreement``: the largest pairwise differences
    between those.
    """

    state: ObjectState
    per_arm_position: FloatArray
    per_arm_rotation: FloatArray
    per_arm_twist: FloatArray
    disagreement: Disagreement


class EndEffectorKinematics(Protocol):
    """One arm's end-effector (or tool) frame at one instant, world frame: ``position`` [m],
    ``rotation`` (world from end-effector), ``twist`` = J q' (linear velocity of the frame's
    origin [m/s], angular velocity [rad/s]). :class:`~.arm_model.ArmTerms` is one."""

    @property
    def position(self) -> FloatArray: ...

    @property
    def rotation(self) -> FloatArray: ...

    @property
    def twist(self) -> FloatArray: ...


@dataclass(frozen=True)
class EndEffectorState:
    """An :class:`EndEffectorKinematics` of its own: position [m], rotation (world from
    end-effector), twist (6) [m/s, rad/s], world frame."""

    position: FloatArray
    rotation: FloatArray
    twist: FloatArray


def end_effector_state_from_pinocchio(
    arm: ArmModel, pose: FloatArray, jacobian: FloatArray, qdot: ArrayLike
) -> EndEffectorState:
    """The end-effector state from what ``arm.pinocchio_terms(q, qdot)`` returned (its pose
    (4 x 4, world from end-effector) and Jacobian J (6 x nv, Pinocchio's joint order, world
    axes)) and ``qdot`` [rad/s or m/s] in command order: twist = J q', as ArmModel.compute
    gives it. The terms the compiled tick computes for every arm, so no second forward
    kinematics (read them before the arm's next ``pinocchio_terms`` call: Pinocchio reuses
    its arrays)."""
    qd = as_finite_array("qdot", qdot, (arm.nv,))
    pose = as_finite_array("pose", pose, (4, 4))
    J = as_finite_array("jacobian", np.asarray(jacobian).reshape(6, -1), (6, arm.nv))
    twist = J[:, arm.joint_index].dot(qd)
    return EndEffectorState(pose[:3, 3].copy(), pose[:3, :3].copy(), twist)


def end_effector_state(arm: ArmModel, q: ArrayLike, qdot: ArrayLike) -> EndEffectorState:
    """Forward kinematics alone at joints ``q`` [rad or m] and ``qdot`` (command order): the
    end-effector (tool) frame's pose and twist, world frame, as ArmModel.compute gives them.
    A second pass where a tick computes them anyway (then use its terms, see the module
    docstring); 10 us, without the dynamics terms. It overwrites ``arm.data``: not between an
    arm's ``pinocchio_terms`` and the use of the Jacobian that returned."""
    q_cmd = as_finite_array("q", q, (arm.nv,))
    v_cmd = as_finite_array("qdot", qdot, (arm.nv,))
    model, data = arm.model, arm.data
    qp = np.zeros(model.nq)
    vp = np.zeros(model.nv)
    qp[arm.joint_index] = q_cmd
    vp[arm.joint_index] = v_cmd
    fid = int(model.getFrameId(arm.tool_frame or arm.ee_frame))
    pin.forwardKinematics(model, data, qp, vp)
    pose = np.asarray(pin.updateFramePlacement(model, data, fid).homogeneous, dtype=np.float64)
    twist = np.asarray(pin.getFrameVelocity(model, data, fid, _WORLD).vector, dtype=np.float64)
    return EndEffectorState(pose[:3, 3].copy(), pose[:3, :3].copy(), twist.copy())


# The fit below is written out in Python floats, arm by arm: for the few 3-vectors and 3 x 3
# matrices of a few arms, numpy's per-call overhead would cost ten times the arithmetic (as in
# trajectory.py and laws.py). Vectors are lists of 3 floats, matrices lists of 3 rows.
Vector = list[float]
Matrix = list[list[float]]


def _cross(a: Sequence[float], b: Sequence[float]) -> Vector:
    """a x b."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _apply(A: Matrix, x: Sequence[float]) -> Vector:
    """A x."""
    return [row[0] * x[0] + row[1] * x[1] + row[2] * x[2] for row in A]


def _times_transpose(A: Matrix, B: Matrix) -> Matrix:
    """A B^T."""
    return [_apply(B, row) for row in A]


def _distance(a: Sequence[float], b: Sequence[float]) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


def _angle_between(A: Matrix, B: Matrix) -> float:
    """The angle [rad] of the rotation A B^T: atan2 of its sine (half the norm of its skew
    part) and its cosine (from its trace), accurate at small angles too."""
    C = _times_transpose(A, B)
    sine = 0.5 * math.hypot(C[2][1] - C[1][2], C[0][2] - C[2][0], C[1][0] - C[0][1])
    return math.atan2(sine, 0.5 * (C[0][0] + C[1][1] + C[2][2] - 1.0))


def _is_rotation(R: Matrix) -> bool:
    """Orthonormal to ROTATION_TOLERANCE (every entry of R R^T - 1) with determinant +1."""
    r0, r1, r2 = R
    c = _cross(r1, r2)
    deviation = max(
        abs(_dot(r0, r0) - 1.0),
        abs(_dot(r1, r1) - 1.0),
        abs(_dot(r2, r2) - 1.0),
        abs(_dot(r0, r1)),
        abs(_dot(r0, r2)),
        abs(_dot(r1, r2)),
    )
    return deviation <= ROTATION_TOLERANCE and _dot(r0, c) > 0.0


def _weights(weights: ArrayLike | None, n: int) -> Vector:
    """alpha (n): the arms' weights, normalised to sum to 1 (default equal)."""
    if weights is None:
        return [1.0 / n] * n
    w = as_finite_array("weights", weights, (n,)).tolist()
    if not all(x > 0.0 for x in w):
        raise ValueError(f"weights must be > 0, one per arm, got {w}")
    total = math.fsum(w)
    return [x / total for x in w]


def _project_to_rotation(M: Matrix) -> Matrix:
    """The rotation nearest M in the Frobenius norm, in SO(3) (not O(3)): U diag(1, 1, d) V^T
    with M = U S V^T (SVD) and d = det(U V^T).

    Where det M > POLAR_NEWTON_MIN_DET (arms that roughly agree: M is then a rotation scaled
    by a little less than 1), that is the orthogonal polar factor of M, computed by Newton's
    iteration X <- (X + X^-T) / 2 in floats, which converges quadratically (to rounding in two
    or three steps for arms within the default tolerance) at a fraction of the SVD's cost;
    else, or if it has not converged in POLAR_NEWTON_STEPS, the SVD decides."""
    X = M
    det = _dot(X[0], _cross(X[1], X[2]))
    if det > POLAR_NEWTON_MIN_DET:
        for _ in range(POLAR_NEWTON_STEPS):
            r0, r1, r2 = X
            # X^-T = cofactor(X) / det X, the cofactor rows the cross products of X's rows
            c0, c1, c2 = _cross(r1, r2), _cross(r2, r0), _cross(r0, r1)
            h = 0.5 / _dot(r0, c0)
            X = [
                [0.5 * r0[0] + h * c0[0], 0.5 * r0[1] + h * c0[1], 0.5 * r0[2] + h * c0[2]],
                [0.5 * r1[0] + h * c1[0], 0.5 * r1[1] + h * c1[1], 0.5 * r1[2] + h * c1[2]],
                [0.5 * r2[0] + h * c2[0], 0.5 * r2[1] + h * c2[1], 0.5 * r2[2] + h * c2[2]],
            ]
            change = max(abs(x - y) for x, y in zip(X[0] + X[1] + X[2], r0 + r1 + r2, strict=True))
            if change <= 1e-15:
                return X
    U, _, Vt = np.linalg.svd(np.array(M))
    if np.linalg.det(U.dot(Vt)) < 0.0:
        U[:, 2] = -U[:, 2]
    R: Matrix = U.dot(Vt).tolist()
    return R


def _solve_spd(A: Matrix, b: Vector) -> Vector:
    """x with A x = b for a symmetric positive-definite 3 x 3 A (Cholesky, in floats)."""
    l00 = math.sqrt(A[0][0])
    l10 = A[1][0] / l00
    l20 = A[2][0] / l00
    l11 = math.sqrt(A[1][1] - l10 * l10)
    l21 = (A[2][1] - l20 * l10) / l11
    l22 = math.sqrt(A[2][2] - l20 * l20 - l21 * l21)
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return [x0, x1, x2]


def _pairs(n: int) -> list[tuple[int, int]]:
    return [(i, j) for i in range(n) for j in range(i + 1, n)]


def _worst(
    distances: Sequence[float], pairs: Sequence[tuple[int, int]], names: Sequence[str]
) -> tuple[float, tuple[str, str]]:
    """The largest of the pairwise ``distances`` and the names of its pair of arms."""
    k = max(range(len(distances)), key=distances.__getitem__)
    i, j = pairs[k]
    return distances[k], (names[i], names[j])


def fuse_object_state(
    ee_position_world: ArrayLike,
    ee_rotation_world: ArrayLike,
    ee_twist_world: ArrayLike,
    r_com_to_grasp_body: ArrayLike,
    rotation_object_to_grasp: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    length_scale_m: float = DEFAULT_LENGTH_SCALE_M,
    tolerance: DisagreementTolerance | None = DEFAULT_TOLERANCE,
    names: Sequence[str] | None = None,
) -> ObjectKinematicsEstimate:
    """The object's state from n rigidly grasping arms' end-effectors (module docstring).

    ``ee_position_world`` (n, 3) [m], ``ee_rotation_world`` (n, 3, 3) (world from
    end-effector), ``ee_twist_world`` (n, 6) [m/s, rad/s]: each end-effector frame from forward
    kinematics at the measured joints, world frame. ``r_com_to_grasp_body`` (n, 3) [m] and
    ``rotation_object_to_grasp`` (n, 3, 3): each grasp (:class:`Grasp`). ``weights`` (n): each
    arm's relative weight alpha(i) > 0 (default equal); ``length_scale_m`` l [m]: the twist
    fit's weight of linear against angular velocity. ``tolerance``: the largest pairwise
    disagreement accepted (None: no check). ``names``: the arms' names for messages (default
    "0", "1", ...).

    Raises :class:`ArmsDisagreeError` (a ValueError) when the arms disagree beyond
    ``tolerance``, ValueError naming the argument (and arm) for malformed input.
    """
    shape = np.shape(ee_position_world)
    n = shape[0] if len(shape) == 2 else -1  # (n, 3): as_finite_array's fast path for arrays
    p_ee = as_finite_array("ee_position_world", ee_position_world, (n, 3))
    n = p_ee.shape[0]
    if n < 1:
        raise ValueError("ee_position_world must hold at least one arm, got 0")
    R_ee = as_finite_array("ee_rotation_world", ee_rotation_world, (n, 3, 3))
    x_ee = as_finite_array("ee_twist_world", ee_twist_world, (n, 6))
    r_body = as_finite_array("r_com_to_grasp_body", r_com_to_grasp_body, (n, 3))
    R_og = as_finite_array("rotation_object_to_grasp", rotation_object_to_grasp, (n, 3, 3))
    labels = [str(i) for i in range(n)] if names is None else [str(s) for s in names]
    if len(labels) != n:
        raise ValueError(f"names must name the {n} arms, got {list(labels)}")
    alpha = _weights(weights, n)
    l2 = as_positive("length_scale_m", length_scale_m) ** 2
    P_ee: list[Vector] = p_ee.tolist()
    X_ee: list[Vector] = x_ee.tolist()
    V_ee = [x[:3] for x in X_ee]
    W_ee = [x[3:] for x in X_ee]
    R_b: list[Vector] = r_body.tolist()
    rotations_ee: list[Matrix] = R_ee.tolist()
    rotations_og: list[Matrix] = R_og.tolist()
    for what, rotations, array in (
        ("ee_rotation_world", rotations_ee, R_ee),
        ("rotation_object_to_grasp", rotations_og, R_og),
    ):
        for i, R_k in enumerate(rotations):
            if not _is_rotation(R_k):
                raise ValueError(
                    f"{what} of arm {labels[i]} must be a rotation matrix (orthonormal, det +1), "
                    f"got {array[i].tolist()}"
                )

    # Each arm alone: the grasp relations solved for the object.
    R_i = [_times_transpose(A, B) for A, B in zip(rotations_ee, rotations_og, strict=True)]
    p_i, v_i = [], []
    for p_k, v_k, w_k, R_k, rb_k in zip(P_ee, V_ee, W_ee, R_i, R_b, strict=True):
        r_k = _apply(R_k, rb_k)  # R(i) r_b(i)
        p_i.append([p_k[0] - r_k[0], p_k[1] - r_k[1], p_k[2] - r_k[2]])
        c = _cross(w_k, r_k)
        v_i.append([v_k[0] - c[0], v_k[1] - c[1], v_k[2] - c[2]])
    if n > 1:
        pairs = _pairs(n)
        d_p, pair_p = _worst([_distance(p_i[i], p_i[j]) for i, j in pairs], pairs, labels)
        d_r, pair_r = _worst([_angle_between(R_i[i], R_i[j]) for i, j in pairs], pairs, labels)
        d_v, pair_v = _worst([_distance(v_i[i], v_i[j]) for i, j in pairs], pairs, labels)
        d_w, pair_w = _worst([_distance(W_ee[i], W_ee[j]) for i, j in pairs], pairs, labels)
        disagreement = Disagreement(d_p, pair_p, d_r, pair_r, d_v, pair_v, d_w, pair_w)
        if tolerance is not None and disagreement.beyond(tolerance):
            raise ArmsDisagreeError(disagreement, tolerance)
    else:
        disagreement = _AGREED

    # Rotation: the chordal mean (the SVD projection of sum alpha(i) R(i)).
    if n == 1:
        rotation = R_i[0]
    else:
        M = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        for a, R_k in zip(alpha, R_i, strict=True):
            for M_row, R_row in zip(M, R_k, strict=True):
                M_row[0] += a * R_row[0]
                M_row[1] += a * R_row[1]
                M_row[2] += a * R_row[2]
        rotation = _project_to_rotation(M)
    # Position: the least-squares fit at that rotation, p = sum alpha(i) (p_ee(i) - R r_b(i)).
    # Twist: the weighted least-squares fit of v_ee = v + w x r, w_ee = w, in closed form
    # (module docstring), about the grasp points' weighted centroid r_bar: d(i) = r(i) - r_bar.
    r = [_apply(rotation, rb_k) for rb_k in R_b]  # r(i) = R r_b(i)
    p, r_bar, v_bar, w_bar = [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3
    for a, p_k, r_k, v_k, w_k in zip(alpha, P_ee, r, V_ee, W_ee, strict=True):
        for j in range(3):
            p[j] += a * (p_k[j] - r_k[j])
            r_bar[j] += a * r_k[j]
            v_bar[j] += a * v_k[j]
            w_bar[j] += a * w_k[j]
    A = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # 1 + P / l^2
    b = w_bar.copy()  # w_bar + sum alpha(i) d(i) x (v_ee(i) - v_bar) / l^2
    for a, r_k, v_k in zip(alpha, r, V_ee, strict=True):
        d = [r_k[0] - r_bar[0], r_k[1] - r_bar[1], r_k[2] - r_bar[2]]
        dd = _dot(d, d)
        c = _cross(d, [v_k[0] - v_bar[0], v_k[1] - v_bar[1], v_k[2] - v_bar[2]])
        s = a / l2
        for i in range(3):
            b[i] += s * c[i]
            A_i = A[i]
            for j in range(3):
                A_i[j] -= s * d[i] * d[j]
            A_i[i] += s * dd
    w = _solve_spd(A, b)
    v = v_bar
    rw = _cross(r_bar, w)
    twist = np.array([v[0] + rw[0], v[1] + rw[1], v[2] + rw[2], *w])
    return ObjectKinematicsEstimate(
        ObjectState(np.array(p), np.array(rotation), twist),
        np.array(p_i),
        np.array(R_i),
        np.concatenate([np.array(v_i), x_ee[:, 3:]], axis=1),
        disagreement,
    )


def object_state_from_arms(
    end_effectors: Sequence[EndEffectorKinematics],
    grasps: Sequence[Grasp],
    *,
    weights: ArrayLike | None = None,
    length_scale_m: float = DEFAULT_LENGTH_SCALE_M,
    tolerance: DisagreementTolerance | None = DEFAULT_TOLERANCE,
    names: Sequence[str] | None = None,
) -> ObjectKinematicsEstimate:
    """:func:`fuse_object_state` from one end-effector state per arm (ArmTerms as
    ArmModel.compute returns them, or :class:`EndEffectorState`) and the controller's grasps,
    in the same order."""
    if len(end_effectors) != len(grasps) or not grasps:
        raise ValueError(
            f"need one grasp per arm and at least one arm, got {len(end_effectors)} arms, "
            f"{len(grasps)} grasps"
        )
    labels = [str(i) for i in range(len(grasps))] if names is None else [str(s) for s in names]
    if len(labels) != len(grasps):
        raise ValueError(f"names must name the {len(grasps)} arms, got {list(labels)}")

    def stacked(field: str, shape: tuple[int, ...], items: Sequence[object]) -> FloatArray:
        return np.array(
            [
                as_finite_array(f"{field} of arm {label}", getattr(item, field), shape)
                for item, label in zip(items, labels, strict=True)
            ]
        )

    return fuse_object_state(
        stacked("position", (3,), end_effectors),
        stacked("rotation", (3, 3), end_effectors),
        stacked("twist", (6,), end_effectors),
        stacked("r_com_to_grasp_body", (3,), grasps),
        stacked("rotation_object_to_grasp", (3, 3), grasps),
        weights=weights,
        length_scale_m=length_scale_m,
        tolerance=tolerance,
        names=labels,
    )
