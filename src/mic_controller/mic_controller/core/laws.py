"""The control laws behind one interface: MIC (Eq. 10-15), OIC, and a per-arm impedance baseline.

Every law first computes, at the object level (shared code, Eq. 10-12):

    a_obj   = x_des'' + M_des^-1 (k_d e' + k_p e + F_c_hat)             (bracket of Eq. 10)
    w_req   = M a_obj + F_w - F_c_hat - F_o                            (braces of Eq. 10)
    F_e,req = G# w_req + (1 - G# G) F_int                              (Eq. 11)
    Q_f(i)  = F_e,req(i)                                               (Eq. 12)

and they differ only in the motion part Q_m(i) of Q(i) = Q_m(i) + Q_f(i) (Eq. 3b):

- MIC (Eq. 15b): the same impedance on every end-effector, its desired motion from the
  object's through the grasp constraint (Eq. 16), its pose from forward kinematics of the
  measured joints:  Q_m(i) = H~(i) [x~_des(i)'' + M_des^-1 (k_d e~(i)' + k_p e~(i)) + T(r_i) M_des^-1 F_c_hat] + C~(i).
  T(r) = [[1, -[r]x], [0, 1]] carries the object's compliant response to F_c_hat to the grasp
  point by rigid-body kinematics; in the paper's 1-DOF case it is 1, i.e. Eq. 15b verbatim.
- OIC (Schneider & Cannon): the impedance at the object level only; each end-effector's
  acceleration follows from a_obj through the grasp kinematics at the measured object state,
  with no end-effector feedback: Q_m(i) = H~(i) (a_obj + alpha x r + w x (w x r), alpha) + C~(i).
- impedance: a standard impedance at each end-effector on its share of the trajectory, no
  object inertia or velocity compensation and no contact-force feedback; the object's weight is
  shared statically: w_req = -F_o.

Joint efforts are tau(i) = J(i)^T Q(i) (plus the null-space posture torque of redundant arms),
clipped to the arm's effort limits.

This module holds the controller and its numpy reference tick, the equations as written
above. The types it takes and returns are in :mod:`.controller_types` (re-exported here);
the compiled tick, which computes the same arithmetic wherever it can decide, is
:mod:`.tick_kernel`, its argument checks and packing :mod:`.kernel_adapter`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mic_controller.core.arm_model import ArmModel, ArmTerms
from mic_controller.core.controller_types import (
    ArmState,
    ControllerInput,
    ControlOutput,
    Diagnostics,
    Grasp,
    Law,
    ObjectState,
    SqueezeSetpoint,
)
from mic_controller.core.estimator import ContactEstimator, ObjectSample
from mic_controller.core.grasp import (
    ORTHONORMAL_TOLERANCE,
    BodyFrameDistribution,
    GraspDistribution,
    RotatedDistribution,
    grasp_matrix,
    squeeze_wrenches,
    weighted_pseudoinverse,
)
from mic_controller.core.impedance import ImpedanceGains
from mic_controller.core.kernel_adapter import KERNEL_AVAILABLE, CompiledTick, compile_kernel
from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.saturation import Saturation
from mic_controller.core.spatial import pose_error
from mic_controller.core.trajectory import grasp_point_acceleration, grasp_point_motion
from mic_controller.core.validation import BoolArray, FloatArray, all_finite, as_finite_array

# The tick's types are controller_types'; importers take them from here.
__all__ = [
    "ArmState",
    "ControlOutput",
    "ControllerInput",
    "CooperativeController",
    "Diagnostics",
    "Grasp",
    "Law",
    "NonFiniteEffortError",
    "ObjectState",
    "SqueezeSetpoint",
]

_FLOAT64 = np.dtype(np.float64)
_EYE3 = np.eye(3)


class NonFiniteEffortError(ValueError):
    """The law produced a NaN or Inf effort; it must never reach a robot."""


@dataclass
class CooperativeController(CompiledTick):
    """n arms, one rigid object, one law. Call :meth:`step` once per control tick.

    A tick is computed by the compiled kernel where it applies (CompiledTick._compiled_step,
    core.kernel_adapter), else by the numpy reference (:meth:`_reference_step`).
    """

    arms: Sequence[ArmModel]
    obj: RigidObject
    grasps: Sequence[Grasp]
    object_gains: ImpedanceGains
    ee_gains: ImpedanceGains
    estimator: ContactEstimator
    law: Law = Law.MIC
    weight: FloatArray | None = None
    squeeze: SqueezeSetpoint = field(default_factory=SqueezeSetpoint)
    # Compute the ticks it covers with the compiled kernel (core.tick_kernel); False: every
    # tick through the numpy code of step() (the reference the kernel is tested against).
    compiled: bool = True
    # Ticks the numpy reference computed although ``compiled`` was on (the kernel could not
    # decide them, or does not cover this configuration).
    reference_ticks: int = field(default=0, init=False, compare=False)
    _accel_commanded_last: FloatArray = field(default_factory=lambda: np.zeros(6), repr=False)
    # Eq. 9 in the body frame, for the grasps and weight it was built for (see _body_frame),
    # and each arm's effort clip bounds: kept between ticks.
    _body_key: list[object] | None = field(default=None, init=False, repr=False, compare=False)
    _body: BodyFrameDistribution | None = field(default=None, init=False, repr=False, compare=False)
    _body_unweighted: bool = field(default=False, init=False, repr=False, compare=False)
    _squeeze_key: tuple[SqueezeSetpoint, BodyFrameDistribution] | None = field(
        default=None, init=False, repr=False, compare=False
    )
    _squeeze_cache: FloatArray = field(
        default_factory=lambda: np.zeros(0), init=False, repr=False, compare=False
    )
    _saturation: list[Saturation] = field(
        default_factory=list, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if len(self.arms) != len(self.grasps) or not self.arms:
            raise ValueError(
                f"need one grasp per arm and at least one arm, got {len(self.arms)} arms, {len(self.grasps)} grasps"
            )
        if len(self.squeeze.pairs) != len(self.squeeze.forces):
            raise ValueError("squeeze: one force per pair")
        self.law = Law.parse(self.law.value if isinstance(self.law, Law) else self.law)
        if self.compiled:
            compile_kernel(len(self.arms))  # now, not at the first tick

    def reset(self) -> None:
        self.estimator.reset()
        self._accel_commanded_last = np.zeros(6)

    def _squeeze_body(self, body: BodyFrameDistribution) -> FloatArray:
        """F_int (Eq. 11) in the object's body frame, for the squeeze setpoint and the grasps
        ``body`` was built for; solved again when either changes."""
        key = (self.squeeze, body)
        if (
            self._squeeze_key is None
            or self._squeeze_key[0] != key[0]
            or self._squeeze_key[1] is not body
        ):
            r_body = np.array([g.r_com_to_grasp_body for g in self.grasps])
            self._squeeze_cache = squeeze_wrenches(r_body, self.squeeze.pairs, self.squeeze.forces)
            self._squeeze_key = key
        return self._squeeze_cache

    def distribution(self, rotation: FloatArray) -> tuple[FloatArray, GraspDistribution]:
        """World-frame r_e(i) (n x 3) and the grasp distribution at object rotation ``rotation``."""
        r = np.array([rotation @ g.r_com_to_grasp_body for g in self.grasps])
        return r, weighted_pseudoinverse(grasp_matrix(r), self.weight)

    def _body_frame(self) -> BodyFrameDistribution | None:
        """Eq. 9 solved once in the body frame, while the grasps and the weight stay what they
        were (compared by value every tick: they may be replaced or edited at any time); None
        where it does not apply (see BodyFrameDistribution.create)."""
        weight = self.weight
        key: list[object] = []
        if weight is not None:
            if type(weight) is not np.ndarray:
                return None
            key.append((weight.dtype, weight.shape, weight.tobytes()))
        for g in self.grasps:
            r = g.r_com_to_grasp_body
            if type(r) is not np.ndarray or r.dtype is not _FLOAT64:
                return None
            key.append(r.tobytes())
        if key != self._body_key:
            self._body = BodyFrameDistribution.create(
                [g.r_com_to_grasp_body for g in self.grasps], weight
            )
            self._body_key = key
            self._body_unweighted = weight is None
        return self._body

    def step(self, inp: ControllerInput) -> ControlOutput:
        """One control tick: joint efforts from this tick's measurements and references.

        Raises ValueError naming the measurement that is malformed or not finite, and
        NonFiniteEffortError if the law produced a non-finite effort. The grasp distribution
        (Eq. 9) is solved once in the object's body frame and rotated each tick while the
        weight commutes with rotations and the measured rotation is proper to rounding
        (grasp.BodyFrameDistribution); otherwise it is solved at the measured rotation.
        """
        if len(inp.arms) != len(self.arms):
            raise ValueError(f"arms: expected {len(self.arms)} arm states, got {len(inp.arms)}")
        if self.compiled and KERNEL_AVAILABLE:
            output = self._compiled_step(inp)
            if output is not None:
                return output
            self.reference_ticks += 1
        return self._reference_step(inp)

    def _reference_step(self, inp: ControllerInput) -> ControlOutput:
        """step() in numpy: every case, every check (the equations as the paper writes them)."""
        n = len(self.arms)
        position, rotation, twist, proper = _checked_object(inp.object)
        des, gains, law = inp.desired, self.object_gains, self.law
        t = inp.t
        if not (math.isfinite(t) if type(t) is float else np.isfinite(t)):
            raise ValueError(f"t must be finite, got {inp.t!r}")
        body = self._body_frame() if proper else None
        dist: GraspDistribution | RotatedDistribution
        if body is None:  # W does not commute with rotations, or R is not proper: Eq. 9 at R
            r, dist = self.distribution(rotation)
        else:
            dist = body.at(rotation)
            r = dist.grasp_points

        # Contact force estimate (Eq. 18-21), from the wrist sensors' net wrench G F_e,meas.
        F_e_meas = np.concatenate(
            [
                as_finite_array(f"arms[{i}].wrench_on_object", a.wrench_on_object, (6,))
                for i, a in enumerate(inp.arms)
            ]
        )
        if inp.contact_wrench_exact is not None:
            as_finite_array("contact_wrench_exact", inp.contact_wrench_exact, (6,))
        sample = ObjectSample(t, position, rotation, twist)
        # M, F_w and F_o (Eq. 4a) once, for the estimator (if it models this object) and the law.
        shared = self.estimator.object is self.obj
        terms = self.obj.terms(rotation, twist[3:]) if shared or law is not Law.IMPEDANCE else None
        F_c_hat = self.estimator.estimate(
            sample,
            dist.net_wrench(F_e_meas),
            des.accel,
            self._accel_commanded_last,
            inp.contact_wrench_exact,
            terms if shared else None,
        )

        # Object level (Eq. 5, 10-12), shared by every law.
        e = pose_error(des.position, des.rotation, position, rotation)
        e_rate = des.twist - twist
        a_obj = gains.commanded_acceleration(des.accel, e, e_rate, F_c_hat)  # Eq. 19
        self._accel_commanded_last = a_obj
        if law is Law.IMPEDANCE:
            w_req = -self.obj.gravity_wrench()
        else:
            assert terms is not None
            w_req = (
                terms.mass_matrix.dot(a_obj)
                + terms.nonlinear_wrench
                - F_c_hat
                - terms.gravity_wrench
            )
        F_e_req = dist.required_end_effector_wrenches(w_req)  # Eq. 11
        if self.squeeze.pairs:
            if body is not None:  # the squeeze lines are fixed in the body: rotate them (Eq. 11)
                F_int = (self._squeeze_body(body).reshape(-1, 3) @ rotation.T).reshape(6 * n)
            else:
                F_int = squeeze_wrenches(position + r, self.squeeze.pairs, self.squeeze.forces)
            F_e_int = dist.internal_wrenches(F_int)
            F_e_req = F_e_req + F_e_int
        else:
            F_e_int = np.zeros(6 * n)
        F_e_req = F_e_req.reshape(n, 6)  # Eq. 12: Q_f(i)

        # Motion part per arm: the only place the laws differ.
        ee_error = np.zeros((n, 6))
        ee_error_rate = np.zeros((n, 6))
        damping = np.zeros(n)
        efforts: list[FloatArray] = []
        raw: list[FloatArray] = []
        clipped: list[BoolArray] = []
        ee_gains = self.ee_gains
        compliance = ee_gains.m_des_inv.dot(F_c_hat)  # Eq. 15b: the end-effector impedance's M_des
        saturation = self._saturation
        while len(saturation) < n:
            saturation.append(Saturation())
        for i, (arm, grasp, state) in enumerate(zip(self.arms, self.grasps, inp.arms, strict=True)):
            try:
                arm_terms = arm.compute(state.q, state.qdot)
            except ValueError as exc:
                raise ValueError(f"arms[{i}]: {exc}") from exc
            damping[i] = arm_terms.damping
            # The end-effector's error against its share of the desired motion (Eq. 16): fed
            # back by MIC and the impedance baseline, only reported (diagnostics) under OIC.
            ee_des = grasp_point_motion(
                des, grasp.r_com_to_grasp_body, grasp.rotation_object_to_grasp
            )
            ee_error[i] = e_i = pose_error(
                ee_des.position, ee_des.rotation, arm_terms.position, arm_terms.rotation
            )
            ee_error_rate[i] = e_rate_i = ee_des.twist - arm_terms.twist
            if law is Law.OIC:
                a_ee = grasp_point_acceleration(a_obj, twist[3:], r[i])
            else:
                a_ee = ee_gains.commanded_acceleration(ee_des.accel, e_i, e_rate_i)
                if law is Law.MIC:  # the object's compliant response, at the grasp point
                    a_ee += _transport_twist(compliance, r[i])
            tau = arm.joint_efforts(arm_terms, self._task_wrench(arm, arm_terms, a_ee) + F_e_req[i])
            if not all_finite(tau):
                raise NonFiniteEffortError(
                    f"arm {i}: the {law.value} law produced a non-finite effort {tau}"
                )
            tau_sat, mask = saturation[i](tau, arm.effort_limits)
            efforts.append(tau_sat)
            raw.append(tau)
            clipped.append(mask)

        diagnostics = Diagnostics(
            object_error=e,
            object_error_rate=e_rate,
            object_accel_commanded=a_obj,
            contact_wrench_estimated=F_c_hat,
            object_wrench_required=w_req,
            ee_wrench_required=F_e_req,
            ee_wrench_internal=F_e_int.reshape(n, 6),
            ee_error=ee_error,
            ee_error_rate=ee_error_rate,
            jacobian_damping=damping,
            grasp_condition_number=dist.condition_number,
            grasp_regularization=dist.regularization,
        )
        return ControlOutput(efforts, raw, clipped, diagnostics)

    @staticmethod
    def _task_wrench(arm: ArmModel, terms: ArmTerms, accel_world: FloatArray) -> FloatArray:
        """Q_m = H~ x~_cmd'' + C~ in the arm's task axes, as a full 6-vector (zeros elsewhere)."""
        if arm.all_task_axes:
            Q_all: FloatArray = terms.task_inertia.dot(accel_world) + terms.task_bias
            return Q_all
        Q = np.zeros(6)
        Q[arm.task_axes] = terms.task_inertia @ accel_world[arm.task_axes] + terms.task_bias
        return Q


def _checked_object(state: ObjectState) -> tuple[FloatArray, FloatArray, FloatArray, bool]:
    """The measured object state, checked: finite, right shapes, a proper rotation. Returns
    position, rotation, twist and whether the rotation is orthonormal to within
    ORTHONORMAL_TOLERANCE with determinant +1 (the body-frame grasp distribution needs it)."""
    position = as_finite_array("object.position", state.position, (3,))
    rotation = as_finite_array("object.rotation", state.rotation, (3, 3))
    twist = as_finite_array("object.twist", state.twist, (6,))
    gram = rotation.dot(rotation.T).tolist()
    deviation = max(
        abs(gram[0][0] - 1.0),
        abs(gram[1][1] - 1.0),
        abs(gram[2][2] - 1.0),
        abs(gram[0][1]),
        abs(gram[0][2]),
        abs(gram[1][2]),
        abs(gram[1][0]),
        abs(gram[2][0]),
        abs(gram[2][1]),
    )
    # Within 1e-6 everywhere passes np.allclose(R R^T, 1, atol=1e-6) (its tolerance is never
    # tighter); otherwise it decides.
    if not deviation <= 1e-6 and not np.allclose(rotation @ rotation.T, _EYE3, atol=1e-6):
        raise ValueError(f"object.rotation must be a rotation matrix, got {rotation.tolist()}")
    if deviation > ORTHONORMAL_TOLERANCE:
        return position, rotation, twist, False
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation.tolist()
    det = (
        r00 * (r11 * r22 - r12 * r21)
        - r01 * (r10 * r22 - r12 * r20)
        + r02 * (r10 * r21 - r11 * r20)
    )
    return position, rotation, twist, det > 0.0  # a reflection passes the check above


def _transport_twist(twist_com: FloatArray, r: FloatArray) -> FloatArray:
    """T(r) twist: a twist (or acceleration increment) at the centre of mass, at point r [m]:
    (v - r x w, w), in floats."""
    v0, v1, v2, w0, w1, w2 = twist_com.tolist()
    r0, r1, r2 = r.tolist()
    return np.array(
        [v0 - (r1 * w2 - r2 * w1), v1 - (r2 * w0 - r0 * w2), v2 - (r0 * w1 - r1 * w0), w0, w1, w2]
    )
