"""The rigid object of Eq. 4a and the rotation/pose helpers it relies on."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.spatial import (
    pose_error,
    quaternion_from_rotation,
    rotation_from_quaternion,
    rotation_from_vector,
    rotation_vector,
)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return rotation_from_vector(rng.uniform(-2.0, 2.0, 3))


def test_the_mass_matrix_carries_the_body_inertia_into_the_world_frame() -> None:
    rng = np.random.default_rng(1)
    box = RigidObject.create(2.0, np.diag([0.01, 0.02, 0.03]))
    R = random_rotation(rng)
    M = box.mass_matrix(R)
    np.testing.assert_allclose(M[:3, :3], 2.0 * np.eye(3))
    np.testing.assert_allclose(M[3:, 3:], R @ np.diag([0.01, 0.02, 0.03]) @ R.T)
    np.testing.assert_allclose(np.linalg.eigvalsh(M[3:, 3:]), [0.01, 0.02, 0.03])


def test_spinning_about_a_principal_axis_needs_no_gyroscopic_moment() -> None:
    box = RigidObject.create(1.0, np.diag([0.01, 0.02, 0.03]))
    np.testing.assert_allclose(box.nonlinear_wrench(np.eye(3), np.array([0, 0, 5.0])), 0.0)
    assert np.linalg.norm(box.nonlinear_wrench(np.eye(3), np.array([1.0, 0, 5.0]))) > 0.0


def test_free_rotation_conserves_angular_momentum_and_energy() -> None:
    """Integrate Eq. 4a with no applied wrench: L_world and the kinetic energy stay constant."""
    box = RigidObject.create(1.0, np.diag([0.01, 0.02, 0.03]), gravity_world=np.zeros(3))

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        R = y[:9].reshape(3, 3)
        w = y[9:]
        alpha = box.acceleration(R, w, np.zeros(6))[3:]
        dR = np.cross(w[None, :], R.T).T  # [w]x R, column by column
        return np.concatenate([dR.reshape(9), alpha])

    w0 = np.array([0.3, 2.0, 0.1])  # near the unstable intermediate axis
    y0 = np.concatenate([np.eye(3).reshape(9), w0])
    sol = solve_ivp(rhs, (0.0, 3.0), y0, rtol=1e-10, atol=1e-12)

    def momentum_and_energy(y: np.ndarray) -> tuple[np.ndarray, float]:
        R, w = y[:9].reshape(3, 3), y[9:]
        I_w = box.inertia_world(R)
        return I_w @ w, 0.5 * float(w @ I_w @ w)

    L0, T0 = momentum_and_energy(sol.y[:, 0])
    L1, T1 = momentum_and_energy(sol.y[:, -1])
    assert np.linalg.norm(sol.y[9:, -1] - w0) > 0.1  # it did tumble
    np.testing.assert_allclose(L1, L0, rtol=1e-6)
    assert pytest.approx(T0, rel=1e-6) == T1


def test_gravity_is_the_known_external_force() -> None:
    box = RigidObject.create(3.0, np.eye(3) * 0.1)
    np.testing.assert_allclose(box.gravity_wrench(), [0, 0, -3.0 * 9.80665, 0, 0, 0])
    acc = box.acceleration(np.eye(3), np.zeros(3), box.gravity_wrench())
    np.testing.assert_allclose(acc, [0, 0, -9.80665, 0, 0, 0])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mass": 0.0, "inertia_body": np.eye(3)}, "object mass must be finite and > 0"),
        ({"mass": float("nan"), "inertia_body": np.eye(3)}, "object mass"),
        ({"mass": 1.0, "inertia_body": -np.eye(3)}, "inertia_body must be positive semidefinite"),
        ({"mass": 1.0, "inertia_body": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "must be symmetric"),
        ({"mass": 1.0, "inertia_body": np.eye(2)}, "inertia_body must be"),
    ],
)
def test_a_bad_object_model_is_refused_with_the_argument_named(
    kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        RigidObject.create(**kwargs)  # type: ignore[arg-type]


def test_rotation_vectors_and_quaternions_round_trip() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        R = random_rotation(rng)
        np.testing.assert_allclose(rotation_from_vector(rotation_vector(R)), R, atol=1e-12)
        np.testing.assert_allclose(
            rotation_from_quaternion(quaternion_from_rotation(R)), R, atol=1e-12
        )


def test_the_orientation_error_is_the_rotation_from_measured_to_desired() -> None:
    rng = np.random.default_rng(3)
    R = random_rotation(rng)
    delta = np.array([0.1, -0.2, 0.3])
    R_des = rotation_from_vector(delta) @ R
    e = pose_error(np.ones(3), R_des, np.zeros(3), R)
    np.testing.assert_allclose(e[:3], np.ones(3))
    np.testing.assert_allclose(e[3:], delta, atol=1e-12)


def test_the_orientation_error_has_no_singularity_short_of_a_half_turn() -> None:
    """Euler-angle errors blow up at gimbal lock; the rotation vector does not."""
    gimbal = rotation_from_vector([0.0, np.pi / 2, 0.0])  # pitch of 90 deg: Euler singularity
    for angle in (0.5, 2.0, np.pi - 1e-3):
        axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
        e = pose_error(
            np.zeros(3), rotation_from_vector(angle * axis) @ gimbal, np.zeros(3), gimbal
        )
        np.testing.assert_allclose(e[3:], angle * axis, atol=1e-9)


def test_a_zero_quaternion_is_refused() -> None:
    with pytest.raises(ValueError, match="quaternion must be non-zero"):
        rotation_from_quaternion(np.zeros(4))
    with pytest.raises(ValueError, match="quaternion must be finite"):
        rotation_from_quaternion(np.array([0, 0, np.inf, 1.0]))


def test_the_terms_at_once_are_the_terms_one_by_one() -> None:
    rng = np.random.default_rng(2)
    box = RigidObject.create(2.0, [[0.02, 0.001, 0.0], [0.001, 0.03, 0.002], [0.0, 0.002, 0.04]])
    for _ in range(5):
        R, w = random_rotation(rng), rng.normal(size=3)
        terms = box.terms(R, w)
        np.testing.assert_array_equal(terms.mass_matrix, box.mass_matrix(R))
        np.testing.assert_array_equal(terms.nonlinear_wrench, box.nonlinear_wrench(R, w))
        np.testing.assert_array_equal(terms.gravity_wrench, box.gravity_wrench())
        np.testing.assert_array_equal(terms.mass_matrix[:3, :3], 2.0 * np.eye(3))
        np.testing.assert_array_equal(terms.mass_matrix[:3, 3:], 0.0)
    # Each call gets its own arrays: editing one M does not reach the next.
    box.mass_matrix(np.eye(3))[0, 0] = 99.0
    assert box.mass_matrix(np.eye(3))[0, 0] == 2.0
