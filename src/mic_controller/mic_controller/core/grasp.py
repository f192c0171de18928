"""Grasp matrix, its weighted pseudoinverse and internal wrenches (paper Eq. 4b, 9, 11).

With world-frame angular velocity (instead of the paper's Euler rates, so S_obj = 1 in
Eq. 4b), the net wrench at the object's centre of mass of the wrenches F_e(i) that the
end-effectors apply at their grasp points is

    G F_e = sum_i [ f(i) ; n(i) + r_e(i) x f(i) ],   G(i) = [[1, 0], [[r_e(i)]x, 1]],

where r_e(i) [m] is the world-frame vector from the centre of mass to grasp point i.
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
