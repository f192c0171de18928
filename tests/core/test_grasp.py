"""Grasp matrix, weighted pseudoinverse and internal wrenches (paper Eq. 4b, 9, 11)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mic_controller.core.grasp import (
    BODY_FRAME_MAX_CONDITION,
    BodyFrameDistribution,
    grasp_matrix,
    squeeze_wrenches,
    weighted_pseudoinverse,
)
from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.spatial import rotation_from_vector

finite = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)


@st.composite
def grasps(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """n = 1..4 grasp points within 1 m of the centre of mass, and an SPD weight W."""
    n = draw(st.integers(min_value=1, max_value=4))
    r = draw(arrays(np.float64, (n, 3), elements=finite))
    diag = draw(arrays(np.float64, (6 * n,), elements=st.floats(0.1, 10.0)))
    return r, np.diag(diag)


@settings(max_examples=60, deadline=None)
@given(grasps())
def test_the_weighted_pseudoinverse_is_a_right_inverse_of_g(
    case: tuple[np.ndarray, np.ndarray],
) -> None:
    r, W = case
    dist = weighted_pseudoinverse(grasp_matrix(r), W)
    assert not dist.regularized
    np.testing.assert_allclose(dist.G @ dist.G_pinv, np.eye(6), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(grasps(), arrays(np.float64, (24,), elements=st.floats(-100.0, 100.0)))
def test_an_internal_wrench_from_the_projector_produces_no_net_object_wrench(
    case: tuple[np.ndarray, np.ndarray], raw: np.ndarray
) -> None:
    r, W = case
    n = r.shape[0]
    dist = weighted_pseudoinverse(grasp_matrix(r), W)
    internal = dist.null_projector @ raw[: 6 * n]
    np.testing.assert_allclose(dist.G @ internal, np.zeros(6), atol=1e-8 * (1 + np.abs(raw).max()))


@settings(max_examples=60, deadline=None)
@given(grasps(), arrays(np.float64, (6,), elements=st.floats(-100.0, 100.0)))
def test_the_distributed_wrenches_add_up_to_the_required_object_wrench(
    case: tuple[np.ndarray, np.ndarray], wrench: np.ndarray
) -> None:
    r, W = case
    dist = weighted_pseudoinverse(grasp_matrix(r), W)
    shares = dist.required_end_effector_wrenches(wrench, np.ones(6 * r.shape[0]))
    np.testing.assert_allclose(dist.G @ shares, wrench, atol=1e-8 * (1 + np.abs(wrench).max()))


@settings(max_examples=40, deadline=None)
@given(grasps())
def test_the_unweighted_pseudoinverse_is_the_minimum_norm_solution(
    case: tuple[np.ndarray, np.ndarray],
) -> None:
    r, _ = case
    G = grasp_matrix(r)
    dist = weighted_pseudoinverse(G)
    np.testing.assert_allclose(dist.G_pinv, np.linalg.pinv(G), atol=1e-9)


def test_g_maps_end_effector_wrenches_to_the_net_wrench_at_the_centre_of_mass() -> None:
    r = np.array([[0.2, -0.1, 0.05], [-0.3, 0.4, 0.0]])
    f = np.array([[1.0, 2.0, 3.0], [-4.0, 0.5, 2.0]])
    m = np.array([[0.1, 0.0, -0.2], [0.0, 0.3, 0.0]])
    F_e = np.concatenate([np.concatenate([f[i], m[i]]) for i in range(2)])
    net = grasp_matrix(r) @ F_e
    np.testing.assert_allclose(net[:3], f.sum(axis=0))
    np.testing.assert_allclose(net[3:], m.sum(axis=0) + np.cross(r, f).sum(axis=0))


def test_a_single_arm_carries_the_whole_object_wrench() -> None:
    box = RigidObject.create(2.0, np.diag([0.01, 0.02, 0.03]))
    r = np.array([[0.15, 0.0, 0.0]])
    share = weighted_pseudoinverse(grasp_matrix(r)).required_end_effector_wrenches(
        -box.gravity_wrench()
    )
    weight = np.array([0.0, 0.0, 2.0 * 9.80665])
    np.testing.assert_allclose(share[:3], weight, atol=1e-12)
    np.testing.assert_allclose(share[3:], -np.cross(r[0], weight), atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_a_symmetric_static_hold_gives_each_of_n_arms_its_share_of_the_weight(n: int) -> None:
    box = RigidObject.create(2.0, np.diag([0.01, 0.02, 0.03]))
    angles = 2 * np.pi * np.arange(n) / n
    r = 0.15 * np.stack([np.cos(angles), np.sin(angles), np.zeros(n)], axis=1)
    dist = weighted_pseudoinverse(grasp_matrix(r))
    shares = dist.required_end_effector_wrenches(-box.gravity_wrench()).reshape(n, 6)
    expected_force = np.array([0.0, 0.0, 2.0 * 9.80665 / n])
    for share in shares:
        np.testing.assert_allclose(share[:3], expected_force, atol=1e-12)
        np.testing.assert_allclose(share[3:], np.zeros(3), atol=1e-12)


def test_two_arms_twisting_an_object_match_the_hand_computed_distribution() -> None:
    # Grasps at (-a, 0, 0) and (a, 0, 0), a moment tau about z. By hand:
    # G G^T = blockdiag(2 I, diag(2, 2 + 2 a^2, 2 + 2 a^2)), lambda_m = (0, 0, c),
    # c = tau / (2 + 2 a^2); F_i = G_i^T lambda: f_1 = (0, -a c, 0), f_2 = (0, a c, 0), n_i = (0, 0, c).
    a, tau = 0.25, 3.0
    c = tau / (2 + 2 * a * a)
    dist = weighted_pseudoinverse(grasp_matrix([[-a, 0, 0], [a, 0, 0]]))
    shares = dist.required_end_effector_wrenches(np.array([0, 0, 0, 0, 0, tau]))
    np.testing.assert_allclose(shares, [0, -a * c, 0, 0, 0, c, 0, a * c, 0, 0, 0, c], atol=1e-12)


def test_the_weight_shifts_load_towards_the_cheaper_arm() -> None:
    r = [[-0.2, 0, 0], [0.2, 0, 0]]
    W = np.diag([1.0] * 6 + [4.0] * 6)  # arm 2's wrenches cost four times as much
    shares = weighted_pseudoinverse(grasp_matrix(r), W).required_end_effector_wrenches(
        np.array([0, 0, 10.0, 0, 0, 0])
    )
    # Arm 1 lifts most of the load; the unequal lift is balanced by wrist moments.
    assert shares[2] > 3.0 * shares[8] > 0.0
    assert shares[2] + shares[8] == pytest.approx(10.0)
    assert shares[4] + shares[10] + 0.2 * (shares[2] - shares[8]) == pytest.approx(0.0)


def test_squeezing_between_a_grasp_pair_is_an_internal_wrench() -> None:
    points = np.array([[-0.15, 0.0, 0.6], [0.15, 0.0, 0.6], [0.0, 0.2, 0.7]])
    r = points - np.array([0.0, 0.05, 0.62])
    F_int = squeeze_wrenches(points, [(0, 1), (1, 2)], [20.0, 5.0])
    np.testing.assert_allclose(grasp_matrix(r) @ F_int, np.zeros(6), atol=1e-12)
    # Arm 0 pushes towards arm 1 (+x) with the squeeze force.
    np.testing.assert_allclose(F_int[:3], [20.0, 0.0, 0.0])
    dist = weighted_pseudoinverse(grasp_matrix(r))
    np.testing.assert_allclose(dist.null_projector @ F_int, F_int, atol=1e-12)


def test_grasps_on_one_line_that_cannot_transmit_moments_are_regularized_and_reported() -> None:
    # Weighting the moments a million million times heavier makes the grasps point contacts:
    # on one line they cannot resist a moment about that line, G W^-1 G^T is singular.
    r = [[-0.2, 0, 0], [0.0, 0, 0], [0.2, 0, 0]]
    W = np.diag(([1.0] * 3 + [1e12] * 3) * 3)
    dist = weighted_pseudoinverse(grasp_matrix(r), W)
    assert dist.regularized
    assert dist.condition_number > 1e8
    shares = dist.required_end_effector_wrenches(np.array([0, 0, 0, 1.0, 0, 0]))
    assert np.all(np.isfinite(shares))
    assert np.abs(shares).max() < 1e3


@pytest.mark.parametrize(
    ("r", "message"),
    [
        (np.zeros((0, 3)), "at least one grasp"),
        ([[0.0, np.nan, 0.0]], "r_com_to_grasp_world must be finite"),
        ([[0.0, 0.0]], "r_com_to_grasp_world must have shape"),
    ],
)
def test_bad_grasp_points_are_refused_with_the_argument_named(r: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        grasp_matrix(r)  # type: ignore[arg-type]


def test_a_weight_that_is_not_positive_definite_is_refused() -> None:
    with pytest.raises(ValueError, match="weight must be positive definite"):
        weighted_pseudoinverse(grasp_matrix([[0.1, 0, 0]]), -np.eye(6))


def test_a_squeeze_pair_with_coinciding_points_is_refused() -> None:
    with pytest.raises(ValueError, match="coincide"):
        squeeze_wrenches([[0, 0, 0], [0, 0, 0]], [(0, 1)], [1.0])
    with pytest.raises(ValueError, match="two distinct grasps"):
        squeeze_wrenches([[0, 0, 0], [1, 0, 0]], [(0, 2)], [1.0])


# -- the body-frame distribution: Eq. 9 once, rotated every tick ---------------------------


def _rotation_invariant_weights(n: int, rng: np.random.Generator) -> list[np.ndarray | None]:
    """None, force against moment, one arm against another, and a coupled K (x) 1_3."""
    per_block = np.diag(np.repeat(rng.uniform(0.1, 10.0, 2 * n), 3))
    per_arm = np.diag(np.repeat(rng.uniform(0.1, 10.0, n), 6))
    K = rng.normal(size=(2 * n, 2 * n))
    coupled = np.kron(K @ K.T + 2 * n * np.eye(2 * n), np.eye(3))
    return [None, per_block, per_arm, coupled]


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_the_rotated_body_frame_distribution_is_the_one_computed_at_the_rotation(n: int) -> None:
    rng = np.random.default_rng(n)
    r_body = rng.uniform(-0.5, 0.5, (n, 3))
    for W in _rotation_invariant_weights(n, rng):
        body = BodyFrameDistribution.create(r_body, W)
        assert body is not None
        for _ in range(5):
            R = rotation_from_vector(rng.uniform(-3.0, 3.0, 3))
            at = body.at(R)
            direct = weighted_pseudoinverse(grasp_matrix(r_body @ R.T), W)
            rotated = at.matrices()
            np.testing.assert_allclose(at.grasp_points, r_body @ R.T, rtol=0, atol=1e-15)
            for a, b in (
                (rotated.G, direct.G),
                (rotated.G_pinv, direct.G_pinv),
                (rotated.null_projector, direct.null_projector),
            ):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * max(1.0, np.abs(b).max()))
            assert at.condition_number == pytest.approx(direct.condition_number, rel=1e-12)
            assert at.regularization == direct.regularization == 0.0
            # What the tick uses: the products, without forming the matrices.
            F = rng.normal(size=6 * n)
            w = rng.normal(size=6)
            np.testing.assert_allclose(at.net_wrench(F), direct.G @ F, rtol=0, atol=1e-13)
            np.testing.assert_allclose(
                at.required_end_effector_wrenches(w, F),
                direct.required_end_effector_wrenches(w, F),
                rtol=0,
                atol=1e-12,
            )
            np.testing.assert_allclose(
                at.internal_wrenches(F), direct.internal_wrenches(F), rtol=0, atol=1e-12
            )


def test_the_body_frame_distribution_declines_what_does_not_rotate_with_the_object() -> None:
    r_body = np.array([[-0.15, 0.0, 0.0], [0.15, 0.0, 0.0]])
    # Anisotropic within a block: W does not commute with rotations.
    assert BodyFrameDistribution.create(r_body, np.diag([1.0, 2.0, 3.0, 1.0, 1.0, 1.0] * 2)) is None
    # A full SPD weight.
    A = np.random.default_rng(0).normal(size=(12, 12))
    assert BodyFrameDistribution.create(r_body, A @ A.T + 12 * np.eye(12)) is None
    # Ill-conditioned (and regularised): left to the direct computation.
    point_contacts = np.diag(([1.0] * 3 + [1e12] * 3) * 2)
    assert weighted_pseudoinverse(grasp_matrix(r_body), point_contacts).regularized
    assert BodyFrameDistribution.create(r_body, point_contacts) is None
    assert BodyFrameDistribution.create(r_body, np.diag(([1.0] * 3 + [1e5] * 3) * 2)) is None
    # Arguments the direct computation refuses (it reports them, every tick).
    assert BodyFrameDistribution.create(r_body, -np.eye(12)) is None
    assert BodyFrameDistribution.create(r_body, np.eye(6)) is None
    assert BodyFrameDistribution.create([[0.0, np.nan, 0.0]]) is None
    assert BodyFrameDistribution.create(np.zeros((0, 3))) is None
    body = BodyFrameDistribution.create(r_body, np.diag(([1.0] * 3 + [10.0] * 3) * 2))
    assert body is not None
    assert body.body.condition_number < BODY_FRAME_MAX_CONDITION
