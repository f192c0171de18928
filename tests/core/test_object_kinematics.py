"""The object's state from rigidly grasping arms' kinematics (core.object_kinematics).

Synthetic end-effector poses and twists made from a known object state through the grasp
relations (p_ee = p + R r_b, R_ee = R R_og, v_ee = v + w x R r_b, w_ee = w) must give that
state back exactly, for one, two and three arms, in any order; with noise on every arm the
fused estimate must beat each arm's own on average; arms that disagree beyond the tolerance
are refused with a message that names them. The adapter is checked on two iiwa holding
dual_arm_box's box, from the terms ArmModel.compute gives (and the compiled tick's
pinocchio_terms rows, and forward kinematics alone, which must all agree).
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pybullet_data
import pytest

from mic_controller.core.arm_model import ArmModel
from mic_controller.core.controller_types import Grasp
from mic_controller.core.object_kinematics import (
    DEFAULT_LENGTH_SCALE_M,
    DEFAULT_TOLERANCE,
    ArmsDisagreeError,
    DisagreementTolerance,
    EndEffectorKinematics,
    EndEffectorState,
    ObjectKinematicsEstimate,
    end_effector_state,
    end_effector_state_from_pinocchio,
    fuse_object_state,
    object_state_from_arms,
)
from mic_controller.core.spatial import rotation_from_vector, rotation_vector

Array = np.ndarray
IIWA = os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf")
EE = "lbr_iiwa_link_7"
IIWA_JOINTS = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]


def random_rotation(rng: np.random.Generator) -> Array:
    """A rotation uniform on SO(3) (a normalised Gaussian quaternion)."""
    x, y, z, w = rng.normal(size=4)
    return np.asarray(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())


def random_object(rng: np.random.Generator) -> tuple[Array, Array, Array]:
    """A centre of mass [m], a rotation and a twist [m/s, rad/s]."""
    return rng.uniform(-1.0, 1.0, 3), random_rotation(rng), rng.uniform(-2.0, 2.0, 6)


def random_grasps(rng: np.random.Generator, n: int) -> tuple[Array, Array]:
    """n grasp points [m] from the centre of mass (body frame) and end-effector rotations."""
    return rng.uniform(-0.4, 0.4, (n, 3)), np.array([random_rotation(rng) for _ in range(n)])


def end_effectors(
    position: Array, rotation: Array, twist: Array, r_body: Array, R_og: Array
) -> tuple[Array, Array, Array]:
    """The end-effector poses and twists a rigidly held object in this state implies."""
    r = r_body @ rotation.T
    p_ee = position + r
    R_ee = np.array([rotation @ R for R in R_og])
    v, w = twist[:3], twist[3:]
    x_ee = np.array([np.concatenate([v + np.cross(w, ri), w]) for ri in r])
    return p_ee, R_ee, x_ee


def assert_state(
    estimate: ObjectKinematicsEstimate,
    position: Array,
    rotation: Array,
    twist: Array,
    atol: float = 1e-12,
) -> None:
    state = estimate.state
    np.testing.assert_allclose(state.position, position, atol=atol)
    np.testing.assert_allclose(state.rotation, rotation, atol=atol)
    np.testing.assert_allclose(state.twist, twist, atol=atol)


# -- exact recovery -------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_recovers_a_known_object_state_exactly(n: int, seed: int) -> None:
    rng = np.random.default_rng(100 * n + seed)
    position, rotation, twist = random_object(rng)
    r_body, R_og = random_grasps(rng, n)
    p_ee, R_ee, x_ee = end_effectors(position, rotation, twist, r_body, R_og)
    estimate = fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og)
    assert_state(estimate, position, rotation, twist)
    # every arm's own estimate is the state too, and they agree
    np.testing.assert_allclose(estimate.per_arm_position, np.tile(position, (n, 1)), atol=1e-12)
    np.testing.assert_allclose(estimate.per_arm_rotation, np.tile(rotation, (n, 1, 1)), atol=1e-12)
    np.testing.assert_allclose(estimate.per_arm_twist, np.tile(twist, (n, 1)), atol=1e-12)
    d = estimate.disagreement
    assert max(d.position_m, d.rotation_rad, d.linear_velocity_m_s, d.angular_velocity_rad_s) < 1e-9


@pytest.mark.parametrize("length_scale", [0.01, DEFAULT_LENGTH_SCALE_M, 100.0])
def test_exact_whatever_the_weights_and_length_scale(length_scale: float) -> None:
    """Consistent arms satisfy every relation: no weighting moves the fit off the state."""
    rng = np.random.default_rng(7)
    position, rotation, twist = random_object(rng)
    r_body, R_og = random_grasps(rng, 3)
    p_ee, R_ee, x_ee = end_effectors(position, rotation, twist, r_body, R_og)
    estimate = fuse_object_state(
        p_ee, R_ee, x_ee, r_body, R_og, weights=[0.2, 5.0, 1.0], length_scale_m=length_scale
    )
    assert_state(estimate, position, rotation, twist, atol=1e-11)


def test_two_arms_at_opposite_faces_give_the_midpoint() -> None:
    """r_b(2) = -r_b(1): the centre of mass is the grasp points' midpoint, at any rotation."""
    rng = np.random.default_rng(3)
    r_body = np.array([[-0.15, 0.0, 0.0], [0.15, 0.0, 0.0]])
    R_og = np.array([random_rotation(rng), random_rotation(rng)])
    p_ee = rng.uniform(-1.0, 1.0, (2, 3))
    R_ee = np.array([random_rotation(rng) @ R for R in R_og])  # rotations that disagree
    estimate = fuse_object_state(p_ee, R_ee, np.zeros((2, 6)), r_body, R_og, tolerance=None)
    np.testing.assert_allclose(estimate.state.position, p_ee.mean(axis=0), atol=1e-12)


def svd_chordal_mean(rotations: Array, weights: Array) -> Array:
    """The reference: the SVD projection of sum alpha(i) R(i) onto SO(3)."""
    U, _, Vt = np.linalg.svd(np.tensordot(weights / weights.sum(), rotations, 1))
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


@pytest.mark.parametrize("spread", [1e-3, 0.3, 1.5, 2.9])
def test_the_rotation_is_the_chordal_mean(spread: float) -> None:
    """Arms that agree (Newton's polar iteration) or do not (down to the SVD): the fused
    rotation is the SVD projection of the weighted sum of the arms' own rotations."""
    rng = np.random.default_rng(int(spread * 1000))
    for n in (2, 3):
        rotation = random_rotation(rng)
        R_i = np.array(
            [rotation_from_vector(rng.normal(0.0, spread, 3)) @ rotation for _ in range(n)]
        )
        r_body, R_og = random_grasps(rng, n)
        weights = rng.uniform(0.5, 2.0, n)
        R_ee = R_i @ R_og
        estimate = fuse_object_state(
            np.zeros((n, 3)), R_ee, np.zeros((n, 6)), r_body, R_og, weights=weights, tolerance=None
        )
        np.testing.assert_allclose(estimate.per_arm_rotation, R_i, atol=1e-14)
        np.testing.assert_allclose(
            estimate.state.rotation, svd_chordal_mean(R_i, weights), atol=1e-12
        )
    # two rotations 170 degrees apart: det sum is 0.008, where the SVD decides
    R_i = np.array([np.eye(3), rotation_from_vector([0.0, 0.0, np.radians(170.0)])])
    estimate = fuse_object_state(
        np.zeros((2, 3)), R_i, np.zeros((2, 6)), np.zeros((2, 3)), np.array([np.eye(3)] * 2),
        tolerance=None,
    )  # fmt: skip
    expected = rotation_from_vector([0.0, 0.0, np.radians(85.0)])
    np.testing.assert_allclose(estimate.state.rotation, expected, atol=1e-12)


# -- order, weights ----------------------------------------------------------------


@pytest.mark.parametrize("n", [2, 3])
def test_invariant_to_the_order_of_the_arms(n: int) -> None:
    rng = np.random.default_rng(11 + n)
    position, rotation, twist = random_object(rng)
    r_body, R_og = random_grasps(rng, n)
    p_ee, R_ee, x_ee = end_effectors(position, rotation, twist, r_body, R_og)
    # disagreeing arms (noise), so that the fit is not trivially the state
    p_ee = p_ee + rng.normal(0.0, 1e-3, p_ee.shape)
    R_ee = np.array([rotation_from_vector(rng.normal(0.0, 2e-3, 3)) @ R for R in R_ee])
    x_ee = x_ee + rng.normal(0.0, 1e-2, x_ee.shape)
    weights = rng.uniform(0.5, 2.0, n)
    names = [f"arm{i}" for i in range(n)]
    reference = fuse_object_state(
        p_ee,
        R_ee,
        x_ee,
        r_body,
        R_og,
        weights=weights,
        names=names,
        tolerance=None,
        length_scale_m=0.3,
    )
    for order in ([1, 0, *range(2, n)], list(range(n))[::-1]):
        permuted = fuse_object_state(
            p_ee[order],
            R_ee[order],
            x_ee[order],
            r_body[order],
            R_og[order],
            weights=weights[order],
            names=[names[i] for i in order],
            tolerance=None,
            length_scale_m=0.3,
        )
        s, t = permuted.state, reference.state
        np.testing.assert_allclose(s.position, t.position, atol=1e-12)
        np.testing.assert_allclose(s.rotation, t.rotation, atol=1e-12)
        np.testing.assert_allclose(s.twist, t.twist, atol=1e-12)
        np.testing.assert_allclose(permuted.per_arm_twist, reference.per_arm_twist[order])
        d, e = permuted.disagreement, reference.disagreement
        assert d.position_m == pytest.approx(e.position_m, abs=1e-15)
        assert set(d.position_arms or ()) == set(e.position_arms or ())


def test_weights_are_relative_and_pull_towards_the_heavier_arm() -> None:
    rng = np.random.default_rng(5)
    position, rotation, twist = random_object(rng)
    r_body, R_og = random_grasps(rng, 2)
    p_ee, R_ee, x_ee = end_effectors(position, rotation, twist, r_body, R_og)
    p_ee[1] += [0.002, 0.0, 0.0]  # arm 1 off by 2 mm
    args = (p_ee, R_ee, x_ee, r_body, R_og)
    equal = fuse_object_state(*args).state
    scaled = fuse_object_state(*args, weights=[3.0, 3.0]).state
    np.testing.assert_allclose(scaled.position, equal.position, atol=1e-15)
    np.testing.assert_allclose(equal.position, position + np.array([0.001, 0.0, 0.0]), atol=1e-12)
    leaning = fuse_object_state(*args, weights=[3.0, 1.0]).state
    np.testing.assert_allclose(
        leaning.position, position + np.array([0.0005, 0.0, 0.0]), atol=1e-12
    )


# -- noise averaging ---------------------------------------------------------------


def squared_errors(truth: tuple[Array, Array, Array], p: Array, R: Array, x: Array) -> Array:
    """Squared errors of a state against the truth: position, rotation, linear, angular velocity."""
    position, rotation, twist = truth
    return np.array(
        [
            np.sum((p - position) ** 2),
            np.sum(rotation_vector(R @ rotation.T) ** 2),
            np.sum((x[:3] - twist[:3]) ** 2),
            np.sum((x[3:] - twist[3:]) ** 2),
        ]
    )


@pytest.mark.parametrize("n", [2, 3])
def test_fused_error_below_each_arms_alone_on_average(n: int) -> None:
    """Independent noise of the same size on every arm (linear velocity noise l times the
    angular, as the length scale assumes): the fused state's mean squared error is below every
    arm's own, for each of position, rotation, linear and angular velocity -- about 1/n of it."""
    rng = np.random.default_rng(20 + n)
    sigma_p, sigma_r, sigma_w = 1e-3, 2e-3, 1e-2
    sigma_v = DEFAULT_LENGTH_SCALE_M * sigma_w
    trials = 400
    fused = np.zeros(4)
    alone = np.zeros((n, 4))
    for _ in range(trials):
        position, rotation, twist = random_object(rng)
        r_body, R_og = random_grasps(rng, n)
        p_ee, R_ee, x_ee = end_effectors(position, rotation, twist, r_body, R_og)
        p_ee = p_ee + rng.normal(0.0, sigma_p, (n, 3))
        R_ee = np.array([rotation_from_vector(rng.normal(0.0, sigma_r, 3)) @ R for R in R_ee])
        x_ee = x_ee + np.concatenate(
            [rng.normal(0.0, sigma_v, (n, 3)), rng.normal(0.0, sigma_w, (n, 3))], axis=1
        )
        estimate = fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og, tolerance=None)
        truth = (position, rotation, twist)
        s = estimate.state
        fused += squared_errors(truth, s.position, s.rotation, s.twist)
        for i in range(n):
            alone[i] += squared_errors(
                truth,
                estimate.per_arm_position[i],
                estimate.per_arm_rotation[i],
                estimate.per_arm_twist[i],
            )
    ratio = fused / alone.min(axis=0)
    assert np.all(ratio < 1.3 / n), f"fused / best arm's mean squared error {ratio}"
    assert np.all(ratio > 0.5 / n), f"fused / best arm's mean squared error {ratio}"


# -- refusal ---------------------------------------------------------------------


def consistent(
    n: int, seed: int = 9
) -> tuple[tuple[Array, Array, Array, Array, Array], Array, Array]:
    """Consistent end-effector states and grasps of n arms, and the object's position, rotation."""
    rng = np.random.default_rng(seed)
    position, rotation, twist = random_object(rng)
    r_body, R_og = random_grasps(rng, n)
    ee = end_effectors(position, rotation, twist, r_body, R_og)
    return (*ee, r_body, R_og), position, rotation


def test_refuses_arms_that_disagree_on_the_position() -> None:
    (p_ee, R_ee, x_ee, r_body, R_og), _, _ = consistent(2)
    p_ee[1] += [0.0, 0.012, 0.0]
    with pytest.raises(ArmsDisagreeError) as info:
        fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og, names=["left", "right"])
    message = str(info.value)
    assert "position: left vs right 0.012 m > 0.005 m" in message, message
    assert "rotation" not in message and "velocity" not in message, message
    assert isinstance(info.value, ValueError)
    assert info.value.disagreement.position_m == pytest.approx(0.012)
    assert info.value.tolerance == DEFAULT_TOLERANCE


def test_refuses_arms_that_disagree_on_the_rotation_and_the_twist() -> None:
    (p_ee, R_ee, x_ee, r_body, R_og), position, rotation = consistent(2)
    # arm 1's end-effector where the box turned 0.03 rad about its centre of mass would put it:
    # the same centre of mass, another rotation
    turned = rotation_from_vector([0.0, 0.0, 0.03]) @ rotation
    R_ee[1] = turned @ R_og[1]
    p_ee[1] = position + turned @ r_body[1]
    x_ee[1, 3:] += [0.5, 0.0, 0.0]
    with pytest.raises(ArmsDisagreeError) as info:
        fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og, names=["left", "right"])
    message = str(info.value)
    assert "rotation: left vs right 0.03 rad > 0.01 rad" in message, message
    assert "angular velocity: left vs right 0.5 rad/s > 0.1 rad/s" in message, message


def test_names_the_arm_that_is_off_among_three() -> None:
    (p_ee, R_ee, x_ee, r_body, R_og), _, _ = consistent(3)
    x_ee[2, :3] += [0.0, 0.0, 0.2]  # arm c's end-effector moves 0.2 m/s faster
    with pytest.raises(ArmsDisagreeError) as info:
        fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og, names=["a", "b", "c"])
    message = str(info.value)
    assert "linear velocity:" in message and "vs c 0.2 m/s > 0.05 m/s" in message, message
    assert info.value.disagreement.linear_velocity_arms in (("a", "c"), ("b", "c"))


def test_within_tolerance_passes_and_no_tolerance_checks_nothing() -> None:
    (p_ee, R_ee, x_ee, r_body, R_og), _, _ = consistent(2)
    p_ee[1] += [0.004, 0.0, 0.0]  # below the default 5 mm
    fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og)
    p_ee[1] += [1.0, 0.0, 0.0]
    estimate = fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og, tolerance=None)
    assert estimate.disagreement.position_m == pytest.approx(1.004)
    with pytest.raises(ArmsDisagreeError, match=r"position: 0 vs 1 1\.004 m > 0\.5 m"):
        fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og, tolerance=DisagreementTolerance(0.5))
    fuse_object_state(p_ee, R_ee, x_ee, r_body, R_og, tolerance=DisagreementTolerance(2.0))


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda a: {**a, "ee_position_world": np.zeros((0, 3))}, "at least one arm"),
        (lambda a: {**a, "ee_twist_world": np.zeros((2, 5))}, "ee_twist_world"),
        (lambda a: {**a, "r_com_to_grasp_body": np.zeros((3, 3))}, "r_com_to_grasp_body"),
        (lambda a: {**a, "ee_position_world": np.full((2, 3), np.nan)}, "must be finite"),
        (
            lambda a: {**a, "rotation_object_to_grasp": np.array([np.eye(3), 2 * np.eye(3)])},
            "rotation_object_to_grasp of arm right must be a rotation",
        ),
        (
            lambda a: {**a, "ee_rotation_world": np.array([-np.eye(3), np.eye(3)])},
            "ee_rotation_world of arm left must be a rotation",
        ),
        (lambda a: {**a, "weights": [1.0, 0.0]}, "weights must be > 0"),
        (lambda a: {**a, "weights": [1.0]}, "weights"),
        (lambda a: {**a, "names": ["left"]}, "names must name the 2 arms"),
        (lambda a: {**a, "length_scale_m": 0.0}, "length_scale_m"),
    ],
)
def test_bad_input_is_named(edit: object, match: str) -> None:
    (p_ee, R_ee, x_ee, r_body, R_og), _, _ = consistent(2)
    args = {
        "ee_position_world": p_ee,
        "ee_rotation_world": R_ee,
        "ee_twist_world": x_ee,
        "r_com_to_grasp_body": r_body,
        "rotation_object_to_grasp": R_og,
        "names": ["left", "right"],
    }
    assert callable(edit)
    with pytest.raises(ValueError, match=match):
        fuse_object_state(**edit(args))


def test_tolerances_must_be_positive() -> None:
    with pytest.raises(ValueError, match="rotation_rad"):
        DisagreementTolerance(rotation_rad=-1.0)


# -- the adapter, on the controller's arm models --------------------------------------

# dual_arm_box: two iiwa face each other and hold a box at x = -0.15 and 0.15 (body frame)
# with its centre of mass at (0, 0, 0.55); INITIAL_Q puts each end-effector on its grasp
# (to the 6 digits it is given with).
INITIAL_Q = np.array([0.0, 0.415101, 0.0, -1.663007, 0.0, -0.507312, 0.0])
BOX_POSITION = np.array([0.0, 0.0, 0.55])


def box_arms() -> tuple[list[ArmModel], list[Grasp]]:
    left = ArmModel(IIWA, EE, base_position=[-0.75, 0.0, 0.0])
    right = ArmModel(
        IIWA, EE, base_position=[0.75, 0.0, 0.0], base_rotation=pin.rpy.rpyToMatrix(0, 0, np.pi)
    )
    grasps = [
        Grasp.create([-0.15, 0.0, 0.0], pin.rpy.rpyToMatrix(0.0, np.pi / 2, 0.0)),
        Grasp.create([0.15, 0.0, 0.0], pin.rpy.rpyToMatrix(0.0, np.pi / 2, np.pi)),
    ]
    return [left, right], grasps


def test_adapter_from_the_ticks_arm_terms_gives_the_box() -> None:
    """ArmTerms as ArmModel.compute returns them each tick: joint velocities that move the
    box with a known twist (each arm's q' = J^+ of its grasp point's twist) give that twist."""
    arms, grasps = box_arms()
    twist = np.array([0.05, -0.1, 0.02, 0.3, -0.2, 0.1])
    terms = []
    for arm, grasp in zip(arms, grasps, strict=True):
        J = arm.compute(INITIAL_Q, np.zeros(7)).jacobian
        r = grasp.r_com_to_grasp_body  # the box is not rotated
        ee_twist = np.concatenate([twist[:3] + np.cross(twist[3:], r), twist[3:]])
        terms.append(arm.compute(INITIAL_Q, np.linalg.pinv(J) @ ee_twist))
    estimate = object_state_from_arms(terms, grasps, names=["left", "right"])
    np.testing.assert_allclose(estimate.state.position, BOX_POSITION, atol=1e-6)
    np.testing.assert_allclose(estimate.state.rotation, np.eye(3), atol=1e-5)
    np.testing.assert_allclose(estimate.state.twist, twist, atol=1e-6)
    assert estimate.disagreement.position_m < 1e-6


def test_the_three_ways_to_an_end_effector_state_agree() -> None:
    """ArmTerms (compute), the compiled tick's pinocchio_terms rows and forward kinematics
    alone, for an arm with a permuted joint order, a rotated base and a tool offset."""
    order = [3, 0, 6, 1, 5, 2, 4]
    arm = ArmModel(
        IIWA,
        EE,
        joint_names=[IIWA_JOINTS[i] for i in order],
        base_position=[0.4, -0.2, 0.9],
        base_rotation=rotation_from_vector([0.3, -1.2, 0.5]),
        ee_offset_position=[0.02, -0.03, 0.12],
        ee_offset_rotation=rotation_from_vector([0.2, 0.1, -0.4]),
    )
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qdot = rng.uniform(-1.5, 1.5, 7), rng.uniform(-1.5, 1.5, 7)
        terms = arm.compute(q, qdot)
        pose, _, J, _, _ = arm.pinocchio_terms(q, qdot)
        for state in (
            end_effector_state_from_pinocchio(arm, pose, J, qdot),
            end_effector_state(arm, q, qdot),
        ):
            np.testing.assert_allclose(state.position, terms.position, atol=1e-12)
            np.testing.assert_allclose(state.rotation, terms.rotation, atol=1e-12)
            np.testing.assert_allclose(state.twist, terms.twist, atol=1e-12)


def test_adapter_refuses_a_mismatch_and_names_the_arm() -> None:
    arms, grasps = box_arms()
    terms = [arm.compute(INITIAL_Q, np.zeros(7)) for arm in arms]
    with pytest.raises(ValueError, match="one grasp per arm"):
        object_state_from_arms(terms, grasps[:1])
    with pytest.raises(ValueError, match="names must name the 2 arms"):
        object_state_from_arms(terms, grasps, names=["left"])
    left = end_effector_state(arms[0], INITIAL_Q, np.zeros(7))
    bad: list[EndEffectorKinematics] = [
        EndEffectorState(left.position, left.rotation, np.zeros(5)),
        terms[1],
    ]
    with pytest.raises(ValueError, match="twist of arm left must have shape"):
        object_state_from_arms(bad, grasps, names=["left", "right"])
    # the right arm holding 2 cm lower than the scenario's grasp: refused
    moved = [grasps[0], Grasp.create([0.15, 0.0, 0.02], grasps[1].rotation_object_to_grasp)]
    with pytest.raises(ArmsDisagreeError, match=r"position: left vs right 0\.02 m > 0\.005 m"):
        object_state_from_arms(terms, moved, names=["left", "right"])
