"""The MIC, OIC and impedance laws on an ideal rigid plant built from the core's own models.

Two 7-DOF KUKA iiwa face each other and hold a box rigidly at two opposite faces. The plant
is the exact rigid-body dynamics of arms + object with the grasp constraints (joint space,
solved as one linear system for the joint accelerations, the object acceleration and the
grasp wrenches), so the closed-loop object acceleration the laws produce can be checked
against the designated impedance of Eq. 17 at any instant, without integration error.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields

import numpy as np
import pybullet_data
import pytest

from mic_controller.core.arm_model import ArmModel
from mic_controller.core.estimator import ContactEstimator
from mic_controller.core.grasp import grasp_matrix
from mic_controller.core.impedance import ImpedanceGains
from mic_controller.core.laws import (
    ArmState,
    ControllerInput,
    ControlOutput,
    CooperativeController,
    Diagnostics,
    Grasp,
    Law,
    ObjectState,
    SqueezeSetpoint,
)
from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.spatial import rotation_from_vector, rotation_vector, skew
from mic_controller.core.trajectory import RigidMotion

IIWA = os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf")
EE = "lbr_iiwa_link_7"
BOX = RigidObject.create(2.0, np.diag([0.0133, 0.0217, 0.0217]))
HOME = np.array([0.0, 0.0, 0.6])
GRASPS = [
    Grasp.create(
        [-0.15, 0.0, 0.0], rotation_from_vector([0.0, np.pi / 2, 0.0])
    ),  # link 7's z into the box
    Grasp.create([0.15, 0.0, 0.0], rotation_from_vector([0.0, -np.pi / 2, 0.0])),
]
GAINS = ImpedanceGains.from_values(
    np.diag([4.0, 4.0, 4.0, 0.1, 0.1, 0.1]),
    np.diag([80.0, 80.0, 80.0, 2.0, 2.0, 2.0]),
    np.diag([400.0, 400.0, 400.0, 10.0, 10.0, 10.0]),
)


def make_arms() -> list[ArmModel]:
    return [
        ArmModel(IIWA, EE, base_position=[-0.8, 0.0, 0.0]),
        ArmModel(
            IIWA,
            EE,
            base_position=[0.8, 0.0, 0.0],
            base_rotation=rotation_from_vector([0, 0, np.pi]),
        ),
    ]


def inverse_kinematics(
    arm: ArmModel, position: np.ndarray, rotation: np.ndarray, q0: np.ndarray
) -> np.ndarray:
    """Damped least squares on the world-frame pose error; converges to 1e-12 here."""
    q = q0.copy()
    for _ in range(200):
        terms = arm.compute(q, np.zeros(arm.nv))
        err = np.concatenate(
            [position - terms.position, rotation_vector(rotation @ terms.rotation.T)]
        )
        if np.abs(err).max() < 1e-12:
            return q
        J = terms.jacobian
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
    raise AssertionError(f"IK did not converge, error {err}")


@dataclass
class RigidWorld:
    arms: list[ArmModel]
    q: list[np.ndarray]
    qdot: list[np.ndarray]
    obj: ObjectState


def rigid_world(rotation: np.ndarray, twist: np.ndarray, position: np.ndarray = HOME) -> RigidWorld:
    """Arms on the box's grasp points (IK), joint rates consistent with the box's twist."""
    arms = make_arms()
    seed = np.array([0.0, 0.7, 0.0, -1.3, 0.0, 0.9, 0.0])
    qs, qdots = [], []
    for arm, grasp in zip(arms, GRASPS, strict=True):
        r = rotation @ grasp.r_com_to_grasp_body
        q = inverse_kinematics(arm, position + r, rotation @ grasp.rotation_object_to_grasp, seed)
        ee_twist = np.concatenate([twist[:3] + np.cross(twist[3:], r), twist[3:]])
        J = arm.compute(q, np.zeros(7)).jacobian
        qs.append(q)
        qdots.append(np.linalg.pinv(J) @ ee_twist)
    return RigidWorld(arms, qs, qdots, ObjectState(position, rotation, twist))


def plant_response(
    world: RigidWorld, efforts: list[np.ndarray], contact: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Object acceleration (6) and grasp wrenches (6n) of the rigid system under ``efforts``.

    Unknowns: qdd_i, x'', F_i (what end-effector i applies on the object). Equations:
      H_i qdd_i + J_i^T F_i = tau_i - h_i                       (arm i, reaction -F_i)
      M x'' - sum G_i F_i = F_c + F_o - F_w                     (Eq. 4a)
      J_i qdd_i - A_i x'' = b_i - J_i' q_i'                      (grasp i is rigid)
    with A_i = [[1, -[r_i]x], [0, 1]] and b_i = (w x (w x r_i), 0).
    """
    n, nv = len(world.arms), 7
    size = n * nv + 6 + 6 * n
    K = np.zeros((size, size))
    rhs = np.zeros(size)
    R, w = world.obj.rotation, world.obj.twist[3:]
    obj_row = n * nv
    K[obj_row : obj_row + 6, obj_row : obj_row + 6] = BOX.mass_matrix(R)
    rhs[obj_row : obj_row + 6] = contact + BOX.gravity_wrench() - BOX.nonlinear_wrench(R, w)
    r_all = np.array([R @ g.r_com_to_grasp_body for g in GRASPS])
    G = grasp_matrix(r_all)
    for i, arm in enumerate(world.arms):
        terms = arm.compute(world.q[i], world.qdot[i])
        qi, fi = slice(i * nv, (i + 1) * nv), slice(obj_row + 6 + 6 * i, obj_row + 12 + 6 * i)
        K[qi, qi] = terms.mass_matrix
        K[qi, fi] = terms.jacobian.T
        rhs[qi] = efforts[i] - terms.bias
        K[obj_row : obj_row + 6, fi] = -G[:, 6 * i : 6 * i + 6]
        A = np.eye(6)
        A[:3, 3:] = -skew(r_all[i])
        K[fi, qi] = terms.jacobian
        K[fi, obj_row : obj_row + 6] = -A
        rhs[fi] = (
            np.concatenate([np.cross(w, np.cross(w, r_all[i])), np.zeros(3)]) - terms.jdot_qdot
        )
    z = np.linalg.solve(K, rhs)
    return z[obj_row : obj_row + 6], z[obj_row + 6 :]


def controller(law: str, squeeze: SqueezeSetpoint | None = None) -> CooperativeController:
    return CooperativeController(
        make_arms(),
        BOX,
        GRASPS,
        GAINS,
        GAINS,
        ContactEstimator(BOX, "exact"),
        law=Law(law),
        squeeze=squeeze or SqueezeSetpoint(),
    )


def control_input(world: RigidWorld, desired: RigidMotion, contact: np.ndarray) -> ControllerInput:
    arms = [ArmState(q, qd, np.zeros(6)) for q, qd in zip(world.q, world.qdot, strict=True)]
    return ControllerInput(0.1, world.obj, arms, desired, contact)


def impedance_residual(
    desired: RigidMotion, world: RigidWorld, accel: np.ndarray, contact: np.ndarray
) -> np.ndarray:
    """M_des e'' + k_d e' + k_p e + F_c, which Eq. 17 says is zero."""
    e = np.concatenate(
        [
            desired.position - world.obj.position,
            rotation_vector(desired.rotation @ world.obj.rotation.T),
        ]
    )
    return (
        GAINS.m_des @ (desired.accel - accel)
        + GAINS.k_d @ (desired.twist - world.obj.twist)
        + GAINS.k_p @ e
        + contact
    )


CONTACT = np.array([-15.0, 3.0, 4.0, 0.2, -0.1, 0.3])


@pytest.fixture(scope="module")
def translated_world() -> RigidWorld:
    """The box displaced and moving in translation only: its end-effectors are rigidly with it."""
    return rigid_world(
        np.eye(3),
        np.array([0.05, -0.02, 0.03, 0.0, 0.0, 0.0]),
        HOME + np.array([0.02, 0.01, -0.03]),
    )


@pytest.fixture(scope="module")
def rotated_world() -> RigidWorld:
    return rigid_world(
        rotation_from_vector([0.1, -0.15, 0.2]), np.array([0.05, -0.02, 0.03, 0.3, -0.2, 0.4])
    )


TRANSLATION_REFERENCE = RigidMotion(
    HOME, np.eye(3), np.array([0.1, 0.0, -0.05, 0, 0, 0]), np.array([0.5, -0.3, 0.2, 0, 0, 0])
)


@pytest.mark.parametrize("law", ["mic", "oic"])
def test_the_rigid_closed_loop_obeys_the_designated_object_impedance(
    law: str, translated_world: RigidWorld
) -> None:
    out = controller(law).step(control_input(translated_world, TRANSLATION_REFERENCE, CONTACT))
    assert not out.any_saturated
    accel, _ = plant_response(translated_world, out.efforts, CONTACT)
    residual = impedance_residual(TRANSLATION_REFERENCE, translated_world, accel, CONTACT)
    np.testing.assert_allclose(residual, 0.0, atol=1e-7)


def test_under_oic_the_rigid_closed_loop_obeys_the_impedance_while_rotating(
    rotated_world: RigidWorld,
) -> None:
    desired = RigidMotion(
        HOME,
        np.eye(3),
        np.array([0.1, 0.0, -0.05, 0.2, 0.0, -0.1]),
        np.array([0.5, -0.3, 0.2, 1.0, 0.5, -0.5]),
    )
    out = controller("oic").step(control_input(rotated_world, desired, CONTACT))
    accel, _ = plant_response(rotated_world, out.efforts, CONTACT)
    np.testing.assert_allclose(
        impedance_residual(desired, rotated_world, accel, CONTACT), 0.0, atol=1e-7
    )


def test_under_mic_each_end_effector_obeys_the_same_impedance(translated_world: RigidWorld) -> None:
    """Eq. 17, first line: M_des e~'' + k_d e~' + k_p e~ + F_c_hat (carried to the grasp point) = 0."""
    ctl = controller("mic")
    out = ctl.step(control_input(translated_world, TRANSLATION_REFERENCE, CONTACT))
    accel, _ = plant_response(translated_world, out.efforts, CONTACT)
    for i, grasp in enumerate(GRASPS):
        r = translated_world.obj.rotation @ grasp.r_com_to_grasp_body
        A = np.eye(6)
        A[:3, 3:] = -skew(r)
        ee_accel = A @ accel  # no rotation: the centripetal term is zero
        ee_desired_accel = A @ TRANSLATION_REFERENCE.accel
        d = out.diagnostics
        residual = (
            GAINS.m_des @ (ee_desired_accel - ee_accel)
            + GAINS.k_d @ d.ee_error_rate[i]
            + GAINS.k_p @ d.ee_error[i]
            + GAINS.m_des @ A @ GAINS.m_des_inv @ CONTACT
        )
        np.testing.assert_allclose(residual, 0.0, atol=1e-7)


def test_mic_and_oic_coincide_for_a_rigid_system(translated_world: RigidWorld) -> None:
    """The paper (Sec. IV): for a rigid manipulator and object both give the same closed loop."""
    inp = control_input(translated_world, TRANSLATION_REFERENCE, CONTACT)
    mic, oic = controller("mic").step(inp), controller("oic").step(inp)
    for a, b in zip(mic.efforts, oic.efforts, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def test_the_squeeze_setpoint_loads_the_grasps_but_does_not_move_the_object(
    translated_world: RigidWorld,
) -> None:
    inp = control_input(translated_world, TRANSLATION_REFERENCE, CONTACT)
    plain = controller("mic").step(inp)
    squeezed = controller("mic", SqueezeSetpoint(((0, 1),), (25.0,))).step(inp)
    accel_plain, grasp_plain = plant_response(translated_world, plain.efforts, CONTACT)
    accel_sq, grasp_sq = plant_response(translated_world, squeezed.efforts, CONTACT)
    np.testing.assert_allclose(accel_sq, accel_plain, atol=1e-8)
    # The left end-effector pushes 25 N more towards the right one, and vice versa.
    np.testing.assert_allclose(
        grasp_sq - grasp_plain, [25, 0, 0, 0, 0, 0, -25, 0, 0, 0, 0, 0], atol=1e-6
    )
    np.testing.assert_allclose(
        squeezed.diagnostics.ee_wrench_internal[0], [25, 0, 0, 0, 0, 0], atol=1e-9
    )


def test_holding_the_box_still_shares_its_weight_between_the_arms() -> None:
    world = rigid_world(np.eye(3), np.zeros(6))
    hold = RigidMotion(HOME, np.eye(3), np.zeros(6), np.zeros(6))
    out = controller("mic").step(control_input(world, hold, np.zeros(6)))
    accel, grasp = plant_response(world, out.efforts, np.zeros(6))
    np.testing.assert_allclose(accel, 0.0, atol=1e-9)
    half_weight = 0.5 * BOX.mass * 9.80665
    np.testing.assert_allclose(grasp.reshape(2, 6)[:, 2], [half_weight, half_weight], atol=1e-8)


def test_the_impedance_baseline_does_not_compensate_the_object_inertia(
    translated_world: RigidWorld,
) -> None:
    inp = control_input(translated_world, TRANSLATION_REFERENCE, np.zeros(6))
    accel_mic, _ = plant_response(
        translated_world, controller("mic").step(inp).efforts, np.zeros(6)
    )
    accel_imp, _ = plant_response(
        translated_world, controller("impedance").step(inp).efforts, np.zeros(6)
    )
    res_mic = impedance_residual(TRANSLATION_REFERENCE, translated_world, accel_mic, np.zeros(6))
    res_imp = impedance_residual(TRANSLATION_REFERENCE, translated_world, accel_imp, np.zeros(6))
    assert np.abs(res_mic).max() < 1e-7
    # The object's 2 kg ride along uncompensated: the error dynamics are off by a visible amount.
    assert (
        np.abs(res_imp[:3]).max()
        > 0.1 * np.abs(GAINS.m_des[:3, :3] @ TRANSLATION_REFERENCE.accel[:3]).max()
    )


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda inp: inp.arms[1].q.__setitem__(3, np.nan), r"arms\[1\]: q must be finite"),
        (lambda inp: inp.object.twist.__setitem__(0, np.inf), "object.twist must be finite"),
        (
            lambda inp: inp.object.rotation.__setitem__((0, 0), 2.0),
            "object.rotation must be a rotation matrix",
        ),
        (
            lambda inp: inp.arms[0].wrench_on_object.__setitem__(5, np.nan),
            r"arms\[0\].wrench_on_object must be finite",
        ),
    ],
)
def test_non_finite_or_malformed_measurements_are_refused_with_their_name(
    translated_world: RigidWorld, mutate: object, message: str
) -> None:
    world = RigidWorld(
        translated_world.arms,
        [q.copy() for q in translated_world.q],
        [qd.copy() for qd in translated_world.qdot],
        ObjectState(
            translated_world.obj.position.copy(),
            translated_world.obj.rotation.copy(),
            translated_world.obj.twist.copy(),
        ),
    )
    inp = control_input(world, TRANSLATION_REFERENCE, CONTACT)
    mutate(inp)  # type: ignore[operator]
    with pytest.raises(ValueError, match=message):
        controller("mic").step(inp)


def test_the_wrong_number_of_arm_states_is_refused(translated_world: RigidWorld) -> None:
    inp = control_input(translated_world, TRANSLATION_REFERENCE, CONTACT)
    short = ControllerInput(inp.t, inp.object, inp.arms[:1], inp.desired, inp.contact_wrench_exact)
    with pytest.raises(ValueError, match="expected 2 arm states, got 1"):
        controller("oic").step(short)


def test_an_unknown_law_is_refused() -> None:
    with pytest.raises(ValueError, match="law must be one of mic, oic, impedance"):
        Law.parse("pid")


def test_efforts_are_clipped_to_the_urdf_limits_and_reported(translated_world: RigidWorld) -> None:
    violent = RigidMotion(HOME, np.eye(3), np.zeros(6), np.array([500.0, 0, 0, 0, 0, 0]))
    out = controller("mic").step(control_input(translated_world, violent, np.zeros(6)))
    assert out.any_saturated
    for tau, raw, mask, arm in zip(
        out.efforts, out.efforts_unsaturated, out.saturated, make_arms(), strict=True
    ):
        assert np.all(np.abs(tau) <= arm.effort_limits + 1e-12)
        np.testing.assert_array_equal(mask, np.abs(raw) > arm.effort_limits)


# -- the tick's fast paths give what the direct computation gives ---------------------------


class _DirectController(CooperativeController):
    """The controller without the body-frame grasp distribution: Eq. 9 solved at every tick's
    rotation, as the reference for the fast path."""

    def _body_frame(self) -> None:
        return None


def _fd1_controller(
    law: str,
    cls: type[CooperativeController] = CooperativeController,
    weight: np.ndarray | None = None,
    arms: list[ArmModel] | None = None,
) -> CooperativeController:
    return cls(
        arms or make_arms(),
        BOX,
        GRASPS,
        GAINS,
        GAINS,
        ContactEstimator(BOX, "fd1"),
        law=Law(law),
        weight=weight,
        squeeze=SqueezeSetpoint(((0, 1),), (12.0,)),
    )


def _random_inputs(ticks: int, seed: int) -> list[ControllerInput]:
    """Arbitrary (not rigidly consistent) measurements around the grasp posture."""
    rng = np.random.default_rng(seed)
    seed_q = np.array([0.0, 0.7, 0.0, -1.3, 0.0, 0.9, 0.0])
    out = []
    for k in range(ticks):
        arms = [
            ArmState(
                seed_q + rng.uniform(-0.2, 0.2, 7), rng.normal(size=7), 10.0 * rng.normal(size=6)
            )
            for _ in GRASPS
        ]
        obj = ObjectState(
            HOME + 0.02 * rng.normal(size=3),
            rotation_from_vector(rng.uniform(-0.5, 0.5, 3)),
            0.2 * rng.normal(size=6),
        )
        desired = RigidMotion(
            HOME + 0.02 * rng.normal(size=3),
            rotation_from_vector(rng.uniform(-0.5, 0.5, 3)),
            0.2 * rng.normal(size=6),
            rng.normal(size=6),
        )
        out.append(ControllerInput(1e-3 * k, obj, arms, desired, None))
    return out


def _assert_same_output(a: ControlOutput, b: ControlOutput, rtol: float) -> None:
    def close(x: object, y: object) -> None:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        np.testing.assert_allclose(x, y, rtol=0, atol=rtol * max(1.0, np.abs(y).max()))

    for x, y in zip(
        a.efforts + a.efforts_unsaturated, b.efforts + b.efforts_unsaturated, strict=True
    ):
        close(x, y)
    for m, k in zip(a.saturated, b.saturated, strict=True):
        np.testing.assert_array_equal(m, k)
    for f in fields(Diagnostics):
        close(getattr(a.diagnostics, f.name), getattr(b.diagnostics, f.name))


W_PER_ARM = np.diag([1.0] * 6 + [3.0] * 6)
W_PER_BLOCK = np.diag(([1.0] * 3 + [0.2] * 3) * 2)


@pytest.mark.parametrize("law", ["mic", "oic", "impedance"])
@pytest.mark.parametrize("weight", [None, W_PER_ARM, W_PER_BLOCK], ids=["1", "arm", "block"])
def test_the_body_frame_grasp_distribution_gives_the_direct_computation(
    law: str, weight: np.ndarray | None
) -> None:
    fast, direct = (
        _fd1_controller(law, weight=weight),
        _fd1_controller(law, _DirectController, weight),
    )
    for inp in _random_inputs(20, seed=3):
        _assert_same_output(fast.step(inp), direct.step(inp), rtol=1e-12)
    assert fast._body is not None  # the fast path was taken


def test_a_rotation_the_body_frame_does_not_fit_takes_the_direct_computation() -> None:
    # R R^T = 1 is all the rotation check asks, so a reflection passes it; the body-frame
    # distribution needs det R = +1 (and orthonormality to rounding).
    fast, direct = _fd1_controller("mic"), _fd1_controller("mic", _DirectController)
    for k, inp in enumerate(_random_inputs(6, seed=4)):
        R = inp.object.rotation
        R = -R if k % 2 else R + 1e-8 * np.outer([1.0, -1.0, 0.5], [0.2, 0.1, -0.3])
        odd = ControllerInput(
            inp.t, ObjectState(inp.object.position, R, inp.object.twist), inp.arms, inp.desired
        )
        _assert_same_output(fast.step(odd), direct.step(odd), rtol=0.0)


def test_editing_the_weight_or_a_grasp_in_place_reaches_the_next_tick() -> None:
    weight = W_PER_ARM.copy()
    grasps = [
        Grasp.create(g.r_com_to_grasp_body.copy(), g.rotation_object_to_grasp) for g in GRASPS
    ]
    ctrl = _fd1_controller("mic", weight=weight)
    ctrl.grasps = grasps
    inputs = _random_inputs(4, seed=5)
    ctrl.step(inputs[0])
    weight[6:, 6:] *= 4.0  # still one scalar per arm: the body frame applies
    grasps[1].r_com_to_grasp_body[2] = 0.03

    reference = _fd1_controller("mic", _DirectController, weight.copy())
    reference.grasps = [
        Grasp.create(g.r_com_to_grasp_body.copy(), g.rotation_object_to_grasp) for g in grasps
    ]
    reference.step(inputs[0])
    for inp in inputs[1:]:
        _assert_same_output(ctrl.step(inp), reference.step(inp), rtol=1e-12)


def test_an_arm_with_its_task_axes_listed_in_another_order_gets_the_same_efforts() -> None:
    reordered = [
        ArmModel(IIWA, EE, base_position=[-0.8, 0.0, 0.0], task_axes=[1, 0, 2, 5, 3, 4]),
        make_arms()[1],
    ]
    a, b = _fd1_controller("mic", arms=reordered), _fd1_controller("mic")
    for inp in _random_inputs(5, seed=6):
        out_a, out_b = a.step(inp), b.step(inp)
        for x, y in zip(out_a.efforts_unsaturated, out_b.efforts_unsaturated, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * np.abs(y).max())


def test_oic_reports_the_end_effector_errors_it_does_not_feed_back(
    translated_world: RigidWorld,
) -> None:
    inp = control_input(translated_world, TRANSLATION_REFERENCE, CONTACT)
    mic, oic = controller("mic").step(inp), controller("oic").step(inp)
    assert np.abs(oic.diagnostics.ee_error).max() > 0.01
    np.testing.assert_allclose(oic.diagnostics.ee_error, mic.diagnostics.ee_error, atol=1e-12)
    np.testing.assert_allclose(
        oic.diagnostics.ee_error_rate, mic.diagnostics.ee_error_rate, atol=1e-12
    )
