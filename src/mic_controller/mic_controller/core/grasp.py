"""Grasp matrix, its weighted pseudoinverse and internal wrenches (paper Eq. 4b, 9, 11).

With world-frame angular velocity (instead of the paper's Euler rates, so S_obj = 1 in
Eq. 4b), the net wrench at the object's centre of mass of the wrenches F_e(i) that the
end-effectors apply at their grasp points is

    G F_e = sum_i [ f(i) ; n(i) + r_e(i) x f(i) ],   G(i) = [[1, 0], [[r_e(i)]x, 1]],

where r_e(i) [m] is the world-frame vector from the centre of mass to grasp point i.

The grasp points are fixed on the object, r_e(i) = R r_b(i), and [R r]x = R [r]x R^T, so
G(R) = B G_b D^T with B = diag(R, R) (6 x 6) and D = diag(B, ..., B) (6n x 6n): the body-frame
G_b is constant. When W^-1 commutes with D as well -- W = 1, or any W whose 3 x 3 blocks are
multiples of the identity (force against moment, one arm against another) --
G W^-1 G^T = B (G_b W^-1 G_b^T) B^T has the singular values of the body-frame one, and

    G# = D G#_b B^T,   1 - G# G = D (1 - G#_b G_b) D^T:

Eq. 9 and 11 need solving once, in the body frame (:class:`BodyFrameDistribution`), and each
tick only rotates wrenches in and out of it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from mic_controller.core.spatial import skew
from mic_controller.core.validation import FloatArray, as_finite_array, as_spd_matrix

# G W^-1 G^T with a condition number above this is regularised (Tikhonov) before inversion.
DEFAULT_MAX_CONDITION = 1e8
# Above this condition number of G W^-1 G^T the rounding of the rotation, which the condition
# number amplifies, would show in the 12th digit: BodyFrameDistribution declines such grasps.
BODY_FRAME_MAX_CONDITION = 1e4
# ... and a rotation farther than this from orthonormal (max |R R^T - 1|) does not commute
# with [r]x well enough: RotatedDistribution is only for rotations orthonormal to rounding.
ORTHONORMAL_TOLERANCE = 1e-12
_EYE3 = np.eye(3)


def grasp_matrix(r_com_to_grasp_world: ArrayLike) -> FloatArray:
    """G (6 x 6n) of Eq. 4b for n grasp points, from the (n, 3) vectors r_e(i) [m], world frame."""
    r = as_finite_array("r_com_to_grasp_world", r_com_to_grasp_world, (-1, 3))
    n = r.shape[0]
    if n < 1:
        raise ValueError("r_com_to_grasp_world must hold at least one grasp point, got 0")
    G = np.zeros((6, 6 * n))
    for i in range(n):
        block = G[:, 6 * i : 6 * i + 6]
        block[:3, :3] = np.eye(3)
        block[3:, 3:] = np.eye(3)
        block[3:, :3] = skew(r[i])
    return G


@dataclass(frozen=True)
class GraspDistribution:
    """G, its weighted pseudoinverse G# = W^-1 G^T (G W^-1 G^T)^-1 (Eq. 9) and the
    null-space projector (1 - G# G) of Eq. 11, for one grasp configuration.

    ``regularization`` is the Tikhonov term that was added to G W^-1 G^T because its
    condition number exceeded ``max_condition`` (0.0 when none was needed);
    ``condition_number`` is that of the unregularised G W^-1 G^T.
    """

    G: FloatArray
    G_pinv: FloatArray
    null_projector: FloatArray
    condition_number: float
    regularization: float

    @property
    def n_grasps(self) -> int:
        return int(self.G.shape[1]) // 6

    @property
    def regularized(self) -> bool:
        return self.regularization > 0.0

    def required_end_effector_wrenches(
        self, object_wrench: FloatArray, internal_wrench: FloatArray | None = None
    ) -> FloatArray:
        """F_e,req = G# object_wrench + (1 - G# G) F_int (Eq. 10 / 11), a 6n-vector.

        ``object_wrench`` [N, N m] is the net wrench the end-effectors must apply at the
        centre of mass (the braces of Eq. 10); ``internal_wrench`` (6n) is projected onto the
        null space of G, so it never moves the object.
        """
        wrenches = self.G_pinv @ object_wrench
        if internal_wrench is not None:
            wrenches = wrenches + self.null_projector @ internal_wrench
        return np.asarray(wrenches, dtype=np.float64)

    def net_wrench(self, wrenches: FloatArray) -> FloatArray:
        """G F_e (Eq. 4b): the net wrench at the centre of mass of the end-effector wrenches
        (6n) applied at the grasp points."""
        return np.asarray(self.G @ wrenches, dtype=np.float64)

    def internal_wrenches(self, internal_wrench: FloatArray) -> FloatArray:
        """(1 - G# G) F_int (Eq. 11): the part of ``internal_wrench`` (6n) in the null space of G."""
        return np.asarray(self.null_projector @ internal_wrench, dtype=np.float64)


def weighted_pseudoinverse(
    G: FloatArray,
    weight: ArrayLike | None = None,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> GraspDistribution:
    """Eq. 9 for a 6 x 6n grasp matrix and a 6n x 6n weight W (default: identity).

    W weighs the end-effector wrenches against each other (e.g. force against moment, or one
    arm against another); it must be symmetric positive definite. An ill-conditioned
    G W^-1 G^T (all grasp points on one line, say) is regularised and reported in the result.
    """
    G = as_finite_array("G", G, (6, -1))
    m = G.shape[1]
    if m == 0 or m % 6:
        raise ValueError(f"G must be 6 x 6n, got shape {G.shape}")
    W_inv = np.eye(m) if weight is None else np.linalg.inv(as_spd_matrix("weight", weight, m))
    A = G @ W_inv @ G.T
    singular_values = np.linalg.svd(A, compute_uv=False)
    smallest = float(singular_values[-1])
    condition = float(singular_values[0] / smallest) if smallest > 0.0 else float("inf")
    regularization = 0.0
    if condition > max_condition:
        # Lift the smallest singular value to largest / max_condition.
        regularization = float(singular_values[0] / max_condition - smallest)
        A = A + regularization * np.eye(6)
    G_pinv = W_inv @ G.T @ np.linalg.inv(A)
    null_projector = np.eye(m) - G_pinv @ G
    return GraspDistribution(G, G_pinv, null_projector, condition, regularization)


def squeeze_wrenches(
    grasp_points_world: ArrayLike,
    pairs: Sequence[tuple[int, int]],
    squeeze_forces: ArrayLike,
) -> FloatArray:
    """Internal wrenches F_int (6n) that squeeze the object between grasp pairs (Eq. 11).

    For pair (i, j) and squeeze force t [N] (> 0 compresses the object), end-effector i pushes
    along the unit vector u from grasp point i towards grasp point j with force t u and
    end-effector j with -t u: equal and opposite forces on one line, so the net force and the
    net moment about any point are zero -- the wrench lies in the null space of G.
    """
    p = as_finite_array("grasp_points_world", grasp_points_world, (-1, 3))
    t = as_finite_array("squeeze_forces", squeeze_forces, (len(pairs),))
    wrenches = np.zeros(6 * p.shape[0])
    for (i, j), tension in zip(pairs, t, strict=True):
        if not (0 <= i < p.shape[0] and 0 <= j < p.shape[0]) or i == j:
            raise ValueError(
                f"squeeze pair ({i}, {j}) must name two distinct grasps of {p.shape[0]}"
            )
        line = p[j] - p[i]
        length = float(np.linalg.norm(line))
        if length < 1e-9:
            raise ValueError(f"squeeze pair ({i}, {j}): the grasp points coincide")
        u = line / length
        wrenches[6 * i : 6 * i + 3] += tension * u
        wrenches[6 * j : 6 * j + 3] -= tension * u
    return wrenches


def _commutes_with_rotations(W: FloatArray) -> bool:
    """Every 3 x 3 block of W exactly a multiple of the identity: then D W D^T = W for every
    D = diag(R, ..., R), and so for W^-1."""
    return bool(np.array_equal(W, np.kron(W[::3, ::3], _EYE3)))


@dataclass(frozen=True)
class BodyFrameDistribution:
    """Eq. 9 and 11 solved once in the object's body frame (see the module docstring).

    ``r_body`` (n x 3) [m]: the grasp points from the centre of mass, body frame; ``body``: the
    distribution of G_b, whose condition number and regularization are those at every rotation.
    Build with :meth:`create`; :meth:`at` gives the distribution at an object rotation.
    """

    r_body: FloatArray
    body: GraspDistribution

    @classmethod
    def create(
        cls,
        r_body: ArrayLike,
        weight: ArrayLike | None = None,
        max_condition: float = DEFAULT_MAX_CONDITION,
    ) -> BodyFrameDistribution | None:
        """The body-frame distribution, or None where it does not apply: a weight that does
        not commute with rotations, a grasp with condition number above
        ``BODY_FRAME_MAX_CONDITION``, or arguments :func:`weighted_pseudoinverse` refuses
        (the direct computation then reports them)."""
        try:
            r = as_finite_array("r_com_to_grasp_body", r_body, (-1, 3))
            if r.shape[0] < 1:
                return None
            W = None if weight is None else as_spd_matrix("weight", weight, 6 * r.shape[0])
            if W is not None and not _commutes_with_rotations(W):
                return None
            body = weighted_pseudoinverse(grasp_matrix(r), W, max_condition)
        except ValueError:
            return None
        if not body.condition_number <= BODY_FRAME_MAX_CONDITION:
            return None
        return cls(r, body)

    def at(self, rotation: FloatArray) -> RotatedDistribution:
        """The distribution at object rotation ``rotation`` (world from body), which must be
        orthonormal to within ``ORTHONORMAL_TOLERANCE``."""
        return RotatedDistribution(self, rotation)


class RotatedDistribution:
    """A :class:`BodyFrameDistribution` at one object rotation R: G, G# and (1 - G# G) applied
    through B and D without forming them (the methods of :class:`GraspDistribution`)."""

    __slots__ = ("_body", "grasp_points", "rotation")

    def __init__(self, body: BodyFrameDistribution, rotation: FloatArray) -> None:
        self._body = body.body
        self.rotation = rotation
        self.grasp_points: FloatArray = body.r_body.dot(rotation.T)  # r_e(i) = R r_b(i), (n, 3)

    @property
    def condition_number(self) -> float:
        return self._body.condition_number

    @property
    def regularization(self) -> float:
        return self._body.regularization

    def _to_body(self, x: FloatArray) -> FloatArray:
        """D^T x (or B^T x): every 3-vector of x turned into the body frame."""
        body: FloatArray = x.reshape(-1, 3).dot(self.rotation).reshape(-1)
        return body

    def _to_world(self, x: FloatArray) -> FloatArray:
        """D x (or B x): every 3-vector of x turned into the world frame."""
        world: FloatArray = x.reshape(-1, 3).dot(self.rotation.T).reshape(-1)
        return world

    def net_wrench(self, wrenches: FloatArray) -> FloatArray:
        """G F_e = B G_b D^T F_e (Eq. 4b)."""
        return self._to_world(self._body.G.dot(self._to_body(wrenches)))

    def required_end_effector_wrenches(
        self, object_wrench: FloatArray, internal_wrench: FloatArray | None = None
    ) -> FloatArray:
        """G# w + (1 - G# G) F_int = D G#_b B^T w + D (1 - G#_b G_b) D^T F_int (Eq. 10 / 11)."""
        wrenches = self._to_world(self._body.G_pinv.dot(self._to_body(object_wrench)))
        if internal_wrench is not None:
            wrenches = wrenches + self.internal_wrenches(internal_wrench)
        return wrenches

    def internal_wrenches(self, internal_wrench: FloatArray) -> FloatArray:
        """(1 - G# G) F_int = D (1 - G#_b G_b) D^T F_int (Eq. 11)."""
        return self._to_world(self._body.null_projector.dot(self._to_body(internal_wrench)))

    def matrices(self) -> GraspDistribution:
        """G, G# and (1 - G# G) at this rotation as matrices (for checks; the tick never forms them)."""
        R, body = self.rotation, self._body
        B = np.kron(np.eye(2), R)
        D = np.kron(np.eye(2 * body.n_grasps), R)
        return GraspDistribution(
            B @ body.G @ D.T,
            D @ body.G_pinv @ B.T,
            D @ body.null_projector @ D.T,
            body.condition_number,
            body.regularization,
        )
