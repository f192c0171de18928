"""The arm model's terms of Eq. 1-2: kinematics against finite differences, dynamics against
PyBullet, the task-space dynamics they define, the null-space posture torque, the damped
inverse near singularities, the joint order, and bad input.

Robots: the 7-DOF KUKA iiwa of pybullet_data (end-effector frame ``lbr_iiwa_link_7``) and the
1-DOF prismatic arm of the paper's case study (``config/urdf/prismatic_1dof.urdf``, frame
``ee``, task axis x).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pybullet as pb
import pybullet_data
import pytest

from mic_controller.core.arm_model import (
    MAX_DAMPING_RATIO,
    SINGULAR_RATIO,
    ArmModel,
    ArmTerms,
    damped_inverse,
)
from mic_controller.core.spatial import rotation_from_vector

IIWA = os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf")
EE = "lbr_iiwa_link_7"
PRISMATIC = str(Path(__file__).resolve().parents[2] / "config" / "urdf" / "prismatic_1dof.urdf")
G = np.array([0.0, 0.0, -9.80665])
IIWA_JOINTS = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]

# A rotated and translated base, and a tool 12 cm out of the flange, tilted.
BASE_POSITION = np.array([0.4, -0.2, 0.9])
BASE_ROTATION = rotation_from_vector([0.3, -1.2, 0.5])
TOOL_POSITION = np.array([0.02, -0.03, 0.12])
TOOL_ROTATION = rotation_from_vector([0.2, 0.1, -0.4])

# A regular configuration of the iiwa (elbow and wrist bent, far from every singularity).
Q_REGULAR = np.array([0.3, 0.8, -0.2, -1.2, 0.4, 0.9, 0.1])


def iiwa(**kwargs: Any) -> ArmModel:
    return ArmModel(IIWA, EE, **kwargs)


ARM_VARIANTS = {
    "upright base": {},
    "rotated translated base": {"base_position": BASE_POSITION, "base_rotation": BASE_ROTATION},
    "rotated base and tool offset": {
        "base_position": BASE_POSITION,
        "base_rotation": BASE_ROTATION,
        "ee_offset_position": TOOL_POSITION,
        "ee_offset_rotation": TOOL_ROTATION,
    },
}


def regular_states(n: int, seed: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Random (q, q') near Q_REGULAR, where J H^-1 J^T is well conditioned (no damping)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield Q_REGULAR + rng.uniform(-0.3, 0.3, 7), rng.uniform(-1.5, 1.5, 7)


def random_states(n: int, seed: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Random (q, q') anywhere in the iiwa's joint limits."""
    rng = np.random.default_rng(seed)
    lower, upper = iiwa().position_lower, iiwa().position_upper
    for _ in range(n):
        yield rng.uniform(lower, upper), rng.uniform(-2.0, 2.0, 7)


def block_rotation(R: np.ndarray) -> np.ndarray:
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    return out


# -- kinematics ----------------------------------------------------------------------------


@pytest.mark.parametrize("variant", list(ARM_VARIANTS))
def test_jacobian_agrees_with_finite_differences_of_forward_kinematics(variant: str) -> None:
    """Column i of J is (d/dq_i of the frame origin [m], the world-frame rotation vector of
    R(q + h e_i) R(q - h e_i)^T / 2h), by central differences."""
    arm = iiwa(**ARM_VARIANTS[variant])
    step = 1e-6
    for q, v in regular_states(3, seed=1):
        J = arm.compute(q, v).jacobian
        for i in range(arm.nv):
            dq = np.zeros(arm.nv)
            dq[i] = step
            plus, minus = arm.compute(q + dq, v), arm.compute(q - dq, v)
            linear = (plus.position - minus.position) / (2 * step)
            angular = pin.log3(plus.rotation @ minus.rotation.T) / (2 * step)
            np.testing.assert_allclose(J[:3, i], linear, atol=1e-8)
            np.testing.assert_allclose(J[3:, i], angular, atol=1e-8)


@pytest.mark.parametrize("variant", list(ARM_VARIANTS))
def test_jdot_qdot_agrees_with_the_finite_difference_of_the_jacobian_along_the_motion(
    variant: str,
) -> None:
    """J' q' = d/dt (J(q + q' t) q') at t = 0: the frame's classical acceleration when the
    joint accelerations are zero."""
    arm = iiwa(**ARM_VARIANTS[variant])
    dt = 1e-6
    for q, v in regular_states(4, seed=2):
        terms = arm.compute(q, v)
        fd = (arm.compute(q + v * dt, v).twist - arm.compute(q - v * dt, v).twist) / (2 * dt)
        np.testing.assert_allclose(terms.jdot_qdot, fd, atol=1e-7 * max(1.0, np.abs(fd).max()))
        assert np.abs(terms.jdot_qdot).max() > 0.1  # a real test: the velocities are not small


def test_twist_is_the_jacobian_times_the_joint_velocities() -> None:
    arm = iiwa(base_position=BASE_POSITION, base_rotation=BASE_ROTATION)
    for q, v in regular_states(2, seed=3):
        terms = arm.compute(q, v)
        np.testing.assert_allclose(terms.twist, terms.jacobian @ v, atol=1e-14)


def test_base_placement_moves_and_turns_every_world_frame_term() -> None:
    """With the base at (p, R): position p + R x0, rotation R R0, J = diag(R, R) J0,
    J' q' = diag(R, R) (J' q')0; H is unchanged and h equals that of the upright arm under
    the gravity R^T g (gravity seen from the base)."""
    upright = iiwa()
    placed = iiwa(base_position=BASE_POSITION, base_rotation=BASE_ROTATION)
    gravity_in_base = iiwa(gravity_world=BASE_ROTATION.T @ G)
    R6 = block_rotation(BASE_ROTATION)
    for q, v in regular_states(3, seed=4):
        t0, t, tg = upright.compute(q, v), placed.compute(q, v), gravity_in_base.compute(q, v)
        np.testing.assert_allclose(
            t.position, BASE_POSITION + BASE_ROTATION @ t0.position, atol=1e-14
        )
        np.testing.assert_allclose(t.rotation, BASE_ROTATION @ t0.rotation, atol=1e-14)
        np.testing.assert_allclose(t.jacobian, R6 @ t0.jacobian, atol=1e-13)
        np.testing.assert_allclose(t.jdot_qdot, R6 @ t0.jdot_qdot, atol=1e-12)
        np.testing.assert_allclose(t.mass_matrix, t0.mass_matrix, atol=1e-13)
        np.testing.assert_allclose(t.bias, tg.bias, atol=1e-12)
        assert np.abs(t.bias - t0.bias).max() > 1.0  # gravity really acts differently
        np.testing.assert_allclose(
            placed.gravity_torque(q), gravity_in_base.gravity_torque(q), atol=1e-12
        )


def test_tool_offset_moves_the_point_and_turns_the_frame_every_term_refers_to() -> None:
    """The tool point is x_ee + R_ee p_off, its frame R_ee R_off; the angular Jacobian is
    the flange's, the linear one J_v - [R_ee p_off]x J_w."""
    flange = iiwa(base_position=BASE_POSITION, base_rotation=BASE_ROTATION)
    tool = iiwa(
        base_position=BASE_POSITION,
        base_rotation=BASE_ROTATION,
        ee_offset_position=TOOL_POSITION,
        ee_offset_rotation=TOOL_ROTATION,
    )
    assert tool.tool_frame is not None and tool.model.existFrame(tool.tool_frame)
    for q, v in regular_states(3, seed=5):
        f, t = flange.compute(q, v), tool.compute(q, v)
        r = f.rotation @ TOOL_POSITION
        np.testing.assert_allclose(t.position, f.position + r, atol=1e-14)
        np.testing.assert_allclose(t.rotation, f.rotation @ TOOL_ROTATION, atol=1e-14)
        np.testing.assert_allclose(t.jacobian[3:], f.jacobian[3:], atol=1e-14)
        r_cross = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        np.testing.assert_allclose(
            t.jacobian[:3], f.jacobian[:3] - r_cross @ f.jacobian[3:], atol=1e-13
        )
        np.testing.assert_allclose(t.mass_matrix, f.mass_matrix, atol=1e-14)  # a frame, no mass
        np.testing.assert_allclose(t.bias, f.bias, atol=1e-14)
        assert not np.allclose(t.task_inertia, f.task_inertia)  # H~ refers to the tool point


def test_prismatic_arm_is_a_mass_on_a_rail() -> None:
    """The case-study arm: x_ee = q + 0.1 m, J = e_x, H = H~ = 120 kg, C~ = -m g_x."""
    arm = ArmModel(PRISMATIC, "ee", task_axes=[0], gravity_world=[-2.0, 0.0, -9.81])
    terms = arm.compute([0.7], [0.3])
    np.testing.assert_allclose(terms.position, [0.8, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(terms.jacobian, np.array([[1.0, 0, 0, 0, 0, 0]]).T, atol=1e-15)
    np.testing.assert_allclose(terms.jdot_qdot, np.zeros(6), atol=1e-15)
    np.testing.assert_allclose(terms.mass_matrix, [[120.0]], rtol=1e-14)
    np.testing.assert_allclose(terms.task_inertia, [[120.0]], rtol=1e-14)
    np.testing.assert_allclose(terms.task_bias, [240.0], rtol=1e-14)  # -m g_x, g_x = -2
    np.testing.assert_allclose(arm.gravity_torque([0.7]), [240.0], rtol=1e-14)
    assert terms.damping == 0.0
    assert arm.joint_efforts(terms, np.array([5.0, 1, 2, 3, 4, 6])).tolist() == [5.0]


# -- dynamics against PyBullet ---------------------------------------------------------------


@pytest.fixture(scope="module")
def bullet_iiwa() -> Iterator[tuple[int, int]]:
    """(client, body): the iiwa in a DIRECT client with the traps of PYBULLET_PINOCCHIO.md
    handled: inertia from the file, damping zeroed on every link, gravity and time step set,
    velocity motors off."""
    client = pb.connect(pb.DIRECT)
    body = pb.loadURDF(
        IIWA, useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client
    )
    pb.setGravity(*G.tolist(), physicsClientId=client)
    pb.setTimeStep(1e-3, physicsClientId=client)
    for link in range(-1, 7):
        pb.changeDynamics(
            body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
            physicsClientId=client,
        )  # fmt: skip
    for j in range(7):
        pb.setJointMotorControl2(body, j, pb.VELOCITY_CONTROL, force=0.0, physicsClientId=client)
    yield client, body
    pb.disconnect(client)


def place_bullet_base(client: int, body: int, position: np.ndarray, rotation: np.ndarray) -> None:
    """PyBullet places the base's centre of mass, not the URDF root: shift by R c."""
    com_local = np.array(pb.getDynamicsInfo(body, -1, physicsClientId=client)[3])
    quat = pin.Quaternion(rotation)
    pb.resetBasePositionAndOrientation(
        body,
        (position + rotation @ com_local).tolist(),
        [quat.x, quat.y, quat.z, quat.w],
        physicsClientId=client,
    )


def set_bullet_state(client: int, body: int, q: np.ndarray, v: np.ndarray) -> None:
    for j in range(7):
        pb.resetJointState(body, j, float(q[j]), float(v[j]), physicsClientId=client)


def test_mass_matrix_bias_gravity_jacobian_and_pose_agree_with_pybullet(
    bullet_iiwa: tuple[int, int],
) -> None:
    """At random states over the whole joint range, upright base at the origin.

    Why upright: PyBullet's calculateInverseDynamics ignores the orientation of a fixed base
    (it applies gravity as if the base were upright), and calculateJacobian answers in base
    coordinates; the rotated base is checked against PyBullet's simulation step below.
    """
    client, body = bullet_iiwa
    place_bullet_base(client, body, np.zeros(3), np.eye(3))
    arm = iiwa()
    zeros = [0.0] * 7
    for q, v in random_states(5, seed=6):
        terms = arm.compute(q, v)
        set_bullet_state(client, body, q, v)
        H = np.array(pb.calculateMassMatrix(body, q.tolist(), physicsClientId=client))
        h = np.array(
            pb.calculateInverseDynamics(body, q.tolist(), v.tolist(), zeros, physicsClientId=client)
        )
        g = np.array(
            pb.calculateInverseDynamics(body, q.tolist(), zeros, zeros, physicsClientId=client)
        )
        J_lin, J_ang = pb.calculateJacobian(
            body, 6, [0.0, 0.0, 0.0], q.tolist(), v.tolist(), zeros, physicsClientId=client
        )
        link = pb.getLinkState(body, 6, computeForwardKinematics=True, physicsClientId=client)
        np.testing.assert_allclose(terms.mass_matrix, H, atol=1e-12)
        np.testing.assert_allclose(terms.bias, h, atol=1e-11)
        np.testing.assert_allclose(arm.gravity_torque(q), g, atol=1e-11)
        np.testing.assert_allclose(terms.jacobian, np.vstack([J_lin, J_ang]), atol=1e-13)
        np.testing.assert_allclose(terms.position, link[4], atol=1e-12)
        # PyBullet stores link orientations as quaternions with ~1e-8 round-off.
        np.testing.assert_allclose(
            terms.rotation, pin.Quaternion(link[5][3], *link[5][:3]).matrix(), atol=1e-7
        )
        np.testing.assert_allclose(terms.mass_matrix_inv @ terms.mass_matrix, np.eye(7), atol=1e-11)


def test_forward_dynamics_agree_with_a_pybullet_step_at_a_rotated_translated_base(
    bullet_iiwa: tuple[int, int],
) -> None:
    """One simulation step from (q, q') under torque tau changes q' by dt H^-1 (tau - h):
    H and h, gravity included, for a base that is turned and moved."""
    client, body = bullet_iiwa
    place_bullet_base(client, body, BASE_POSITION, BASE_ROTATION)
    arm = iiwa(base_position=BASE_POSITION, base_rotation=BASE_ROTATION)
    dt = 1e-3
    rng = np.random.default_rng(7)
    for q, v in regular_states(4, seed=7):
        terms = arm.compute(q, v)
        tau = terms.bias + rng.uniform(-5.0, 5.0, 7)  # near equilibrium: moderate accelerations
        set_bullet_state(client, body, q, v)
        pb.setJointMotorControlArray(
            body, list(range(7)), pb.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=client
        )
        pb.stepSimulation(physicsClientId=client)
        v_next = np.array([pb.getJointState(body, j, physicsClientId=client)[1] for j in range(7)])
        qdd = np.linalg.solve(terms.mass_matrix, tau - terms.bias)
        np.testing.assert_allclose((v_next - v) / dt, qdd, atol=1e-9 * max(1.0, np.abs(qdd).max()))
        # and gravity alone holds the arm still
        set_bullet_state(client, body, q, np.zeros(7))
        hold = arm.gravity_torque(q)
        pb.setJointMotorControlArray(
            body, list(range(7)), pb.TORQUE_CONTROL, forces=hold.tolist(), physicsClientId=client
        )
        pb.stepSimulation(physicsClientId=client)
        v_next = np.array([pb.getJointState(body, j, physicsClientId=client)[1] for j in range(7)])
        np.testing.assert_allclose(v_next, np.zeros(7), atol=1e-12)


# -- task-space dynamics (Eq. 1-2) -------------------------------------------------------------


def end_effector_acceleration(arm: ArmModel, terms: ArmTerms, tau: np.ndarray) -> np.ndarray:
    """x'' = J q'' + J' q' with q'' from H q'' + h = tau (Pinocchio's ABA, own Data)."""
    order = [arm.model.joints[arm.model.getJointId(n)].idx_v for n in arm.joint_names]
    q, v, t = np.zeros(arm.nv), np.zeros(arm.nv), np.zeros(arm.nv)
    q[order], v[order], t[order] = terms.q, terms.qdot, tau
    qdd = np.asarray(pin.aba(arm.model, arm.model.createData(), q, v, t))[order]
    return terms.jacobian @ qdd + terms.jdot_qdot


PERM = [4, 0, 6, 2, 1, 5, 3]  # command slot k holds URDF joint PERM[k]

TASK_VARIANTS: dict[str, tuple[dict[str, Any], list[int] | None, list[int]]] = {
    "iiwa, 6 axes, rotated base": (
        {"base_position": BASE_POSITION, "base_rotation": BASE_ROTATION},
        None,
        list(range(7)),
    ),
    "iiwa, 6 axes, permuted joints, tool": (
        {
            "joint_names": [IIWA_JOINTS[i] for i in PERM],
            "ee_offset_position": TOOL_POSITION,
            "ee_offset_rotation": TOOL_ROTATION,
        },
        None,
        PERM,
    ),
    "iiwa, position only": ({"base_rotation": BASE_ROTATION}, [0, 1, 2], list(range(7))),
    "iiwa, 4 mixed axes": ({}, [5, 0, 3, 2], list(range(7))),
}


@pytest.mark.parametrize("variant", list(TASK_VARIANTS))
def test_task_space_force_produces_the_acceleration_of_eq_1(variant: str) -> None:
    """With tau = J^T Q, the task acceleration J q'' + J' q' is H~^-1 (Q - C~) (Eq. 1):
    the defining property of H~ = (J H^-1 J^T)^-1 and C~ = H~ (J H^-1 h - J' q')."""
    kwargs, axes, order = TASK_VARIANTS[variant]
    arm = iiwa(task_axes=axes, **kwargs)
    rng = np.random.default_rng(8)
    for q, v in regular_states(4, seed=8):
        terms = arm.compute(q[order], v[order])
        assert terms.damping == 0.0
        Q = rng.uniform(-20.0, 20.0, 6)
        tau = arm.joint_efforts(terms, Q)
        accel = end_effector_acceleration(arm, terms, tau)[arm.task_axes]
        expected = np.linalg.solve(terms.task_inertia, Q[arm.task_axes] - terms.task_bias)
        assert np.abs(expected).max() > 1.0
        np.testing.assert_allclose(accel, expected, atol=1e-9 * np.abs(expected).max())


def test_prismatic_arm_obeys_eq_1_along_its_rail() -> None:
    arm = ArmModel(PRISMATIC, "ee", task_axes=[0], gravity_world=[-2.0, 0.0, -9.81])
    terms = arm.compute([0.2], [-0.4])
    Q = np.array([600.0, 0, 0, 0, 0, 0])
    accel = end_effector_acceleration(arm, terms, arm.joint_efforts(terms, Q))
    np.testing.assert_allclose(accel[0], (600.0 - 240.0) / 120.0, rtol=1e-14)


def test_null_space_posture_torque_produces_no_task_space_acceleration() -> None:
    """The posture torque of the redundant iiwa, (1 - J^T Jbar^T) tau_0, is dynamically
    consistent: J H^-1 of it is zero, so Eq. 1 holds with the posture term on."""
    arm = iiwa(
        base_position=BASE_POSITION,
        base_rotation=BASE_ROTATION,
        rest_q=Q_REGULAR + 0.5,  # far from the states below: a large posture torque
        posture_stiffness=50.0,
        posture_damping=5.0,
    )
    rng = np.random.default_rng(9)
    for q, v in regular_states(4, seed=9):
        terms = arm.compute(q, v)
        Q = rng.uniform(-20.0, 20.0, 6)
        tau = arm.joint_efforts(terms, Q)
        tau_null = tau - terms.jacobian.T @ Q
        assert np.linalg.norm(tau_null) > 1.0  # the posture torque is really there
        joint_accel = np.linalg.solve(terms.mass_matrix, tau_null)
        assert np.linalg.norm(terms.jacobian @ joint_accel) < 1e-10 * np.linalg.norm(joint_accel)
        accel = end_effector_acceleration(arm, terms, tau)
        expected = np.linalg.solve(terms.task_inertia, Q - terms.task_bias)
        np.testing.assert_allclose(accel, expected, atol=1e-9 * max(1.0, np.abs(expected).max()))


def test_posture_torque_pulls_the_joints_towards_the_rest_posture_in_the_null_space() -> None:
    """tau_0 = -k (q - q_rest) - d q' projected: the null-space motion it causes reduces
    the posture error (positive work against it), and no gains mean no posture torque."""
    rest = Q_REGULAR + 0.3
    arm = iiwa(rest_q=rest, posture_stiffness=50.0)
    bare = iiwa(rest_q=rest)
    terms = arm.compute(Q_REGULAR, np.zeros(7))
    Q = np.zeros(6)
    tau_null = arm.joint_efforts(terms, Q)
    np.testing.assert_array_equal(
        bare.joint_efforts(bare.compute(Q_REGULAR, np.zeros(7)), Q), np.zeros(7)
    )
    joint_accel = np.linalg.solve(terms.mass_matrix, tau_null)
    assert float(joint_accel @ (rest - Q_REGULAR)) > 0.0


# -- damping near singularities ----------------------------------------------------------------


def test_no_damping_at_a_regular_configuration_and_the_plain_inverse() -> None:
    arm = iiwa()
    for q, v in regular_states(5, seed=10):
        terms = arm.compute(q, v)
        A = terms.task_jacobian @ terms.mass_matrix_inv @ terms.task_jacobian.T
        assert terms.damping == 0.0
        np.testing.assert_allclose(terms.task_inertia @ A, np.eye(6), atol=1e-9)
        np.testing.assert_array_equal(terms.task_inertia, terms.task_inertia.T)


def unit_acceleration_efforts(arm: ArmModel, q: np.ndarray) -> tuple[ArmTerms, np.ndarray]:
    """tau = J^T H~ x'' for x'' = 1 m/s^2 and 1 rad/s^2 on every axis, at rest."""
    terms = arm.compute(q, np.zeros(arm.nv))
    return terms, arm.joint_efforts(terms, terms.task_inertia @ np.ones(6))


@pytest.mark.parametrize("epsilon", [0.0, 1e-9, 1e-6, 1e-4])
def test_stretched_iiwa_is_damped_continuously(epsilon: float) -> None:
    """q = 0 stretches the iiwa straight up (singular: the tip cannot move vertically);
    at and next to it the inverse is damped, the damping is reported, and the efforts do
    not jump between q = 0 and its neighbourhood."""
    arm = iiwa()
    terms, tau = unit_acceleration_efforts(arm, np.full(7, epsilon))
    assert 0.0 < terms.damping <= MAX_DAMPING_RATIO**2
    assert np.all(np.isfinite(terms.task_inertia))
    _, tau_zero = unit_acceleration_efforts(arm, np.zeros(7))
    np.testing.assert_allclose(tau, tau_zero, atol=1e-6 + 100.0 * epsilon)


def test_efforts_stay_bounded_on_the_way_out_of_the_stretched_singularity() -> None:
    """From q = 0 to a bent arm (q = 0.1 everywhere, undamped) the efforts for a unit task
    acceleration stay within a few tens of N m: no 1/distance blow-up next to the singularity
    (a per-row scaled criterion missed it: 2.5e4 N m at q = 1e-4)."""
    arm = iiwa()
    largest = 0.0
    damped = []
    for epsilon in np.geomspace(1e-9, 0.1, 60):
        terms, tau = unit_acceleration_efforts(arm, np.full(7, epsilon))
        largest = max(largest, float(np.abs(tau).max()))
        damped.append(terms.damping > 0.0)
    assert largest < 50.0  # [N m]
    assert damped[0] and not damped[-1]


def test_damping_does_not_depend_on_how_the_base_is_turned() -> None:
    """Singularity is judged on a rotation-invariant measure: turning the base turns H~ and
    leaves the damping as it is (a per-row scaling of J H^-1 J^T would not)."""
    q = np.full(7, 1e-4)
    upright = iiwa().compute(q, np.zeros(7))
    turned = iiwa(base_rotation=BASE_ROTATION).compute(q, np.zeros(7))
    assert upright.damping > 0.0
    assert turned.damping == pytest.approx(upright.damping, rel=1e-9)
    R6 = block_rotation(BASE_ROTATION)
    np.testing.assert_allclose(
        turned.task_inertia, R6 @ upright.task_inertia @ R6.T, rtol=1e-7, atol=1e-7
    )


def spd_with_scaled_spectrum(eigenvalues: list[float], seed: int) -> np.ndarray:
    """A 6x6 J H^-1 J^T-like matrix whose block-scaled form has the spectrum s = eigenvalues
    (the last one is adjusted so that s sums to 6), with block scales 0.5 [1/kg] and
    40 [1/(kg m^2)]: S = U diag(s) U^T with U = [[V, V], [W, -W]] / sqrt(2) (V, W orthogonal)
    has the diagonal mean sum(s) / 6 = 1 in both blocks, so D^-1/2 A D^-1/2 is S itself."""
    s = np.array(eigenvalues, dtype=float)
    s[-1] = 6.0 - s[:-1].sum()
    assert s[-1] > 0.0
    rng = np.random.default_rng(seed)
    V, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    W, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    U = np.block([[V, V], [W, -W]]) / np.sqrt(2.0)
    S = U @ np.diag(s) @ U.T
    d = np.sqrt(np.array([0.5, 0.5, 0.5, 40.0, 40.0, 40.0]))
    return np.asarray(S * np.outer(d, d))


def test_damped_inverse_is_the_plain_inverse_when_well_conditioned() -> None:
    for s_min in [0.5, 0.05, 3.0 * SINGULAR_RATIO]:  # the last one fails the cheap bound
        A = spd_with_scaled_spectrum([s_min, 0.3, 0.8, 1.0, 1.3, 2.0], seed=11)
        inverse, lam2 = damped_inverse(A)
        assert lam2 == 0.0
        np.testing.assert_allclose(inverse @ A, np.eye(6), atol=1e-9)


def block_scaled(A: np.ndarray) -> np.ndarray:
    """D^-1/2 A D^-1/2 with D the mean diagonal of A over the linear and the angular block."""
    blocks = np.array([np.mean(np.diag(A)[:3])] * 3 + [np.mean(np.diag(A)[3:])] * 3)
    return np.asarray(A / np.sqrt(np.outer(blocks, blocks)))


@pytest.mark.parametrize("s_min", [0.9 * SINGULAR_RATIO, 0.5 * SINGULAR_RATIO, 1e-6, 0.0])
def test_damped_inverse_damps_below_the_threshold_by_the_documented_amount(s_min: float) -> None:
    """l^2 = (1 - (s_min / SINGULAR_RATIO)^2) MAX_DAMPING_RATIO^2 on the block-scaled
    matrix, and the inverse is D^-1/2 U diag(s / (s^2 + l^2)) U^T D^-1/2."""
    A = spd_with_scaled_spectrum([s_min, 0.3, 0.8, 1.0, 1.3, 2.0], seed=12)
    blocks = np.array([np.mean(np.diag(A)[:3])] * 3 + [np.mean(np.diag(A)[3:])] * 3)
    s, U = np.linalg.eigh(block_scaled(A))
    assert s[0] == pytest.approx(s_min, abs=1e-12)
    inverse, lam2 = damped_inverse(A)
    expected_lam2 = (1.0 - (max(s[0], 0.0) / SINGULAR_RATIO) ** 2) * MAX_DAMPING_RATIO**2
    assert lam2 == pytest.approx(expected_lam2, rel=1e-6, abs=1e-15)
    assert lam2 > 0.0
    expected = (U * (s / (s * s + lam2))) @ U.T / np.sqrt(np.outer(blocks, blocks))
    np.testing.assert_allclose(inverse, expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())
    # bounded: D^1/2 A^-1 D^1/2 never exceeds 1 / SINGULAR_RATIO, however close to singular
    scaled_inverse = inverse * np.sqrt(np.outer(blocks, blocks))
    assert np.linalg.norm(scaled_inverse, 2) <= (1.0 + 1e-9) / SINGULAR_RATIO


def test_damping_is_continuous_across_the_threshold() -> None:
    """Just above and just below SINGULAR_RATIO the inverses nearly coincide."""
    above = damped_inverse(
        spd_with_scaled_spectrum([1.001 * SINGULAR_RATIO, 0.3, 0.8, 1.0, 1.3, 2.0], 14)
    )
    below = damped_inverse(
        spd_with_scaled_spectrum([0.999 * SINGULAR_RATIO, 0.3, 0.8, 1.0, 1.3, 2.0], 14)
    )
    assert above[1] == 0.0 < below[1] < 1e-2 * MAX_DAMPING_RATIO**2
    np.testing.assert_allclose(below[0], above[0], rtol=5e-3, atol=5e-3 * np.abs(above[0]).max())


def test_damped_inverse_of_a_matrix_with_a_dead_direction_is_finite() -> None:
    """A direction the arm cannot move in at all gets zero task inertia, full damping, and
    the others s / (s^2 + l^2) on the block-scaled matrix."""
    A = np.diag([1.0, 1.0, 0.0, 4.0, 4.0, 4.0])
    inverse, lam2 = damped_inverse(A)
    assert lam2 == pytest.approx(MAX_DAMPING_RATIO**2)
    linear_scale = 2.0 / 3.0  # the mean of the linear diagonal
    s = 1.0 / linear_scale
    np.testing.assert_allclose(
        np.diag(inverse),
        [s / (s * s + lam2) / linear_scale] * 2 + [0.0] + [1.0 / (1.0 + lam2) / 4.0] * 3,
        rtol=1e-12,
    )


def test_damped_inverse_of_other_sizes_uses_one_unit_block_unless_told() -> None:
    """A 3 x 3 (say, a position-only task) is one block; ``angular_rows`` splits it."""
    A = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 0.5]])
    for rows in (None, [False, False, True]):
        inverse, lam2 = damped_inverse(A, rows)
        assert lam2 == 0.0
        np.testing.assert_allclose(inverse @ A, np.eye(3), atol=1e-12)
    with pytest.raises(ValueError, match=r"^angular_rows must have 3 entries"):
        damped_inverse(A, [True])


@pytest.mark.parametrize(
    "s_min", [10.0 * SINGULAR_RATIO, 1.01 * SINGULAR_RATIO, 0.5 * SINGULAR_RATIO]
)
def test_damped_inverse_does_not_depend_on_the_order_of_the_rows(s_min: float) -> None:
    """The twist layout (linear rows first) and any other order of the same rows agree."""
    rng = np.random.default_rng(11)
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    D = np.diag([2.0, 2.0, 2.0, 40.0, 40.0, 40.0]) ** 0.5  # mixed units: 1/kg vs 1/(kg m^2)
    A = D @ U @ np.diag([1.0, 0.7, 0.4, 0.2, 0.05, s_min]) @ U.T @ D
    A = 0.5 * (A + A.T)
    order = np.array([3, 0, 4, 1, 5, 2])
    inverse, lam2 = damped_inverse(A)
    permuted, lam2_permuted = damped_inverse(A[np.ix_(order, order)], (order >= 3).tolist())
    assert lam2_permuted == pytest.approx(lam2, rel=1e-9, abs=1e-15)
    np.testing.assert_allclose(
        permuted, inverse[np.ix_(order, order)], rtol=0, atol=1e-10 * np.abs(inverse).max()
    )


@pytest.mark.parametrize(
    ("A", "message"),
    [
        (np.full((6, 6), np.nan), "A must be finite"),
        (np.zeros((6, 5)), "A must be a non-empty square matrix"),
        (np.zeros((6, 6)), "positive semidefinite and non-zero"),
    ],
)
def test_damped_inverse_rejects_what_it_cannot_invert(A: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        damped_inverse(A)


# -- joint order, snapshots -------------------------------------------------------------------


def test_permuted_joint_names_permute_every_joint_space_term() -> None:
    """Joints given in another command order: every joint-space term is permuted the same
    way, every task-space term is unchanged."""
    perm = PERM
    kwargs = {
        "base_position": BASE_POSITION,
        "base_rotation": BASE_ROTATION,
        "rest_q": Q_REGULAR + 0.2,
        "posture_stiffness": 30.0,
    }
    urdf_order = iiwa(**kwargs)
    permuted = iiwa(
        joint_names=[IIWA_JOINTS[i] for i in perm], **{**kwargs, "rest_q": (Q_REGULAR + 0.2)[perm]}
    )
    assert permuted.joint_names == [IIWA_JOINTS[i] for i in perm]
    np.testing.assert_array_equal(permuted.effort_limits, urdf_order.effort_limits[perm])
    np.testing.assert_array_equal(permuted.position_lower, urdf_order.position_lower[perm])
    np.testing.assert_array_equal(permuted.position_upper, urdf_order.position_upper[perm])
    Q = np.array([3.0, -2.0, 5.0, 0.4, -0.3, 0.2])
    for q, v in regular_states(3, seed=13):
        a, b = urdf_order.compute(q, v), permuted.compute(q[perm], v[perm])
        np.testing.assert_allclose(b.jacobian, a.jacobian[:, perm], atol=1e-15)
        np.testing.assert_allclose(b.mass_matrix, a.mass_matrix[np.ix_(perm, perm)], atol=1e-15)
        np.testing.assert_allclose(
            b.mass_matrix_inv, a.mass_matrix_inv[np.ix_(perm, perm)], atol=1e-12
        )
        np.testing.assert_allclose(b.bias, a.bias[perm], atol=1e-13)
        for name in ("position", "rotation", "twist", "jdot_qdot", "task_inertia", "task_bias"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(
            permuted.joint_efforts(b, Q), urdf_order.joint_efforts(a, Q)[perm], atol=1e-9
        )
        np.testing.assert_allclose(
            permuted.gravity_torque(q[perm]), urdf_order.gravity_torque(q)[perm], atol=1e-13
        )


def test_terms_are_not_overwritten_by_the_next_compute() -> None:
    arm = iiwa()
    first = arm.compute(Q_REGULAR, np.ones(7))
    saved = {
        name: np.copy(getattr(first, name)) for name in ArmTerms.__slots__ if name != "damping"
    }
    arm.compute(Q_REGULAR + 0.4, -np.ones(7))
    for name, value in saved.items():
        np.testing.assert_array_equal(getattr(first, name), value, err_msg=name)


def test_list_input_gives_the_same_terms_as_arrays() -> None:
    arm = iiwa()
    a = arm.compute(Q_REGULAR, np.ones(7))
    b = arm.compute(Q_REGULAR.tolist(), [1] * 7)
    np.testing.assert_array_equal(a.task_inertia, b.task_inertia)
    np.testing.assert_array_equal(a.task_bias, b.task_bias)


# -- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("q", "qdot", "argument"),
    [
        ([np.nan, 0, 0, 0, 0, 0, 0], np.zeros(7), "q"),
        (np.zeros(7), [0, 0, np.inf, 0, 0, 0, 0], "qdot"),
        (np.zeros(6), np.zeros(7), "q"),
        (np.zeros(7), np.zeros((7, 1)), "qdot"),
        (np.array([np.nan] * 7), np.zeros(7), "q"),
        (["a"] * 7, np.zeros(7), "q"),
    ],
)
def test_bad_joint_state_is_rejected_naming_the_argument(q: Any, qdot: Any, argument: str) -> None:
    arm = iiwa()
    with pytest.raises(ValueError, match=rf"^{argument} must"):
        arm.compute(q, qdot)


def test_bad_gravity_torque_input_is_rejected_naming_q() -> None:
    with pytest.raises(ValueError, match=r"^q must"):
        iiwa().gravity_torque([0.0, np.inf, 0, 0, 0, 0, 0])


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"urdf_path": "/no/such/robot.urdf"}, "urdf_path"),
        ({"ee_frame": "lbr_iiwa_link_8"}, "ee_frame"),
        ({"joint_names": [*IIWA_JOINTS[:6], "elbow"]}, "joint_names"),
        ({"joint_names": IIWA_JOINTS[:6]}, "joint_names"),
        ({"joint_names": [*IIWA_JOINTS[:6], IIWA_JOINTS[0]]}, "joint_names"),
        ({"joint_names": "lbr_iiwa_joint_1"}, "joint_names"),
        ({"task_axes": [6]}, "task_axes"),
        ({"task_axes": [-1, 2]}, "task_axes"),
        ({"task_axes": [0, 0]}, "task_axes"),
        ({"task_axes": []}, "task_axes"),
        ({"task_axes": [0.5]}, "task_axes"),
        ({"base_position": [0.0, np.nan, 0.0]}, "base_position"),
        ({"base_rotation": 2.0 * np.eye(3)}, "base_rotation"),
        ({"base_rotation": np.diag([1.0, 1.0, -1.0])}, "base_rotation"),  # a reflection
        ({"gravity_world": [0.0, 0.0]}, "gravity_world"),
        ({"rest_q": np.zeros(6)}, "rest_q"),
        ({"posture_stiffness": -1.0}, "posture_stiffness"),
        ({"posture_damping": np.nan}, "posture_damping"),
        ({"ee_offset_position": [0.0, 0.1]}, "ee_offset_position"),
        ({"ee_offset_rotation": np.ones((3, 3))}, "ee_offset_rotation"),
    ],
)
def test_bad_construction_arguments_are_rejected_naming_the_argument(
    kwargs: dict[str, Any], argument: str
) -> None:
    args: dict[str, Any] = {"urdf_path": IIWA, "ee_frame": EE, **kwargs}
    with pytest.raises(ValueError, match=rf"^{argument}\b"):
        ArmModel(**args)


@pytest.mark.parametrize(
    ("setting", "value"),
    [
        ("rest_q", np.zeros(6)),
        ("rest_q", [0.0, np.nan, 0, 0, 0, 0, 0]),
        ("effort_limits", np.ones(6)),
        ("effort_limits", [1.0, np.nan, 1, 1, 1, 1, 1]),
        ("effort_limits", ["a"] * 7),
        ("posture_stiffness", -1.0),
        ("posture_damping", np.inf),
    ],
)
def test_bad_settings_are_rejected_naming_them_and_leave_the_arm_as_it_was(
    setting: str, value: Any
) -> None:
    arm = iiwa()
    before = arm.kernel_constants.copy()
    with pytest.raises(ValueError, match=rf"^{setting}\b"):
        setattr(arm, setting, value)
    np.testing.assert_array_equal(arm.kernel_constants, before)


def test_settings_are_views_of_the_kernel_constants() -> None:
    """What the compiled tick reads (ArmModel.kernel_constants) follows every setting, whether
    assigned or edited in place; assigning copies (the array assigned stays the caller's)."""
    arm = ArmModel(IIWA, EE, task_axes=[0, 1, 2, 5], rest_q=np.full(7, 0.1), posture_damping=2.0)
    c = arm.kernel_constants
    nv, m = 7, 4
    assert (c[0], c[1], c[2], c[3]) == (nv, m, 0.0, 2.0)
    np.testing.assert_array_equal(c[4 : 4 + nv], arm.joint_index)
    np.testing.assert_array_equal(c[4 + nv : 4 + nv + m], [0, 1, 2, 5])
    rest, limits = c[4 + nv + m : 4 + 2 * nv + m], c[4 + 2 * nv + m : 4 + 3 * nv + m]
    np.testing.assert_array_equal(rest, 0.1)
    np.testing.assert_array_equal(limits, np.asarray(arm.model.effortLimit)[arm.joint_index])
    np.testing.assert_array_equal(c[4 + 3 * nv + m :].reshape(m, m), arm.block_mean)
    arm.rest_q[2] = 0.5  # in place
    mine = np.full(7, 3.0)
    arm.effort_limits = mine  # assigned
    arm.posture_stiffness = 7
    mine[0] = 99.0
    assert rest[2] == 0.5 and c[2] == 7.0 and isinstance(arm.posture_stiffness, float)
    np.testing.assert_array_equal(limits, 3.0)
    np.testing.assert_array_equal(arm.effort_limits, 3.0)


def test_task_axes_what_is_derived_from_them_and_the_kernel_constants_are_read_only() -> None:
    """The block means and the kernel constants' copy of the axes are made when the arm is
    built: neither the axes nor the constants can be changed behind them."""
    arm = ArmModel(IIWA, EE, task_axes=[0, 1, 2])
    for fixed in (arm.task_axes, arm.block_mean, arm.joint_index, arm.kernel_constants):
        with pytest.raises(ValueError, match="read-only"):
            fixed[0] = 1
    with pytest.raises(AttributeError):
        arm.task_axes = np.array([3, 4, 5])  # type: ignore[misc]


def test_a_urdf_pinocchio_cannot_parse_is_rejected_naming_urdf_path(tmp_path: Path) -> None:
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(ValueError, match=r"^urdf_path"):
        ArmModel(broken, "a")
