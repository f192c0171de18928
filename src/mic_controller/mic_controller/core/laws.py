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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike

from mic_controller.core.arm_model import ArmModel, ArmTerms
from mic_controller.core.estimator import ContactEstimator, EstimatorMode, ObjectSample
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
from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.saturation import Saturation
from mic_controller.core.spatial import pose_error
from mic_controller.core.trajectory import (
    RigidMotion,
    grasp_point_acceleration,
    grasp_point_motion,
)
from mic_controller.core.validation import (
    BoolArray,
    FloatArray,
    all_finite,
    as_finite_array,
    parse_choice,
)

try:  # the compiled tick (numba); without it every tick takes the numpy code below
    from mic_controller.core import tick_kernel
except ImportError:  # pragma: no cover - numba is in requirements.lock
    tick_kernel = None  # type: ignore[assignment]

_FLOAT64 = np.dtype(np.float64)
# Enum members looked up once (an enum member's attribute lookup costs ~70 ns every tick).
_EXACT, _FD1, _FD2, _FD3 = (
    EstimatorMode.EXACT,
    EstimatorMode.FD1,
    EstimatorMode.FD2,
    EstimatorMode.FD3,
)
_DESIRED = EstimatorMode.DESIRED
_EYE3 = np.eye(3)
_EMPTY = np.zeros(0)
_ZEROS6 = np.zeros(6)


class Law(StrEnum):
    MIC = "mic"
    OIC = "oic"
    IMPEDANCE = "impedance"

    @classmethod
    def parse(cls, name: str) -> Law:
        return parse_choice(cls, "law", name)


@dataclass(frozen=True)
class Grasp:
    """Where an end-effector holds the object, in the object's body frame.

    r_com_to_grasp_body [m]: the grasp point from the centre of mass; rotation_object_to_grasp:
    the end-effector frame's orientation relative to the object frame when grasped.
    """

    r_com_to_grasp_body: FloatArray
    rotation_object_to_grasp: FloatArray

    @classmethod
    def create(
        cls, r_com_to_grasp_body: ArrayLike, rotation_object_to_grasp: ArrayLike | None = None
    ) -> Grasp:
        r = as_finite_array("r_com_to_grasp_body", r_com_to_grasp_body, (3,))
        R = (
            np.eye(3)
            if rotation_object_to_grasp is None
            else as_finite_array("rotation_object_to_grasp", rotation_object_to_grasp, (3, 3))
        )
        return cls(r, R)


@dataclass(frozen=True)
class SqueezeSetpoint:
    """Internal force setpoint: squeeze force [N] (> 0 compresses) between grasp pairs (Eq. 11)."""

    pairs: tuple[tuple[int, int], ...] = ()
    forces: tuple[float, ...] = ()


@dataclass(frozen=True)
class ObjectState:
    """Measured object: centre-of-mass position [m], rotation (world from body), twist (6)."""

    position: FloatArray
    rotation: FloatArray
    twist: FloatArray


@dataclass(frozen=True)
class ArmState:
    """Measured arm: joints (command order) and the wrist sensor's wrench.

    ``wrench_on_object`` [N, N m]: the wrench this end-effector applies on the object, at its
    grasp point, world frame.
    """

    q: FloatArray
    qdot: FloatArray
    wrench_on_object: FloatArray


@dataclass(frozen=True)
class ControllerInput:
    """One tick's measurements and references. ``t`` [s] is the sensor time."""

    t: float
    object: ObjectState
    arms: Sequence[ArmState]
    desired: RigidMotion
    contact_wrench_exact: FloatArray | None = None


@dataclass
class Diagnostics:
    """What a tick computed, for /mic/state. Arrays per arm are stacked along axis 0."""

    object_error: FloatArray
    object_error_rate: FloatArray
    object_accel_commanded: FloatArray
    contact_wrench_estimated: FloatArray
    object_wrench_required: FloatArray
    ee_wrench_required: FloatArray
    ee_wrench_internal: FloatArray
    ee_error: FloatArray
    ee_error_rate: FloatArray
    jacobian_damping: FloatArray
    grasp_condition_number: float
    grasp_regularization: float

    @property
    def grasp_regularized(self) -> bool:
        return self.grasp_regularization > 0.0

    @property
    def jacobian_damped(self) -> bool:
        return any(damping > 0.0 for damping in self.jacobian_damping.tolist())


@dataclass
class ControlOutput:
    """Joint efforts per arm (after saturation), what the law asked for, and which joints clipped."""

    efforts: list[FloatArray]
    efforts_unsaturated: list[FloatArray]
    saturated: list[BoolArray]
    diagnostics: Diagnostics

    @property
    def any_saturated(self) -> bool:
        return any(bool(s.any()) for s in self.saturated)


class NonFiniteEffortError(ValueError):
    """The law produced a NaN or Inf effort; it must never reach a robot."""


@dataclass
class CooperativeController:
    """n arms, one rigid object, one law. Call :meth:`step` once per control tick."""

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
    _layout: tick_kernel.Layout | None = field(default=None, init=False, repr=False, compare=False)
    # The kernel's packed constants (_kernel_constants) and the objects they were packed from.
    _constants_key: tuple[object, ...] = field(default=(), init=False, repr=False, compare=False)
    # None when they are not what the kernel's entry point reads (see _kernel_constants).
    _constants: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = field(
        default=None, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if len(self.arms) != len(self.grasps) or not self.arms:
            raise ValueError(
                f"need one grasp per arm and at least one arm, got {len(self.arms)} arms, {len(self.grasps)} grasps"
            )
        if len(self.squeeze.pairs) != len(self.squeeze.forces):
            raise ValueError("squeeze: one force per pair")
        self.law = Law.parse(self.law.value if isinstance(self.law, Law) else self.law)
        if self.compiled and tick_kernel is not None:
            tick_kernel.compile_for(len(self.arms))  # now, not at the first tick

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
        if self.compiled and tick_kernel is not None:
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

    def _kernel_constants(
        self, body: BodyFrameDistribution
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
        """The kernel's object model, grasp distribution, squeeze and impedances
        (tick_kernel.pack_constants), packed again when the object, the body-frame
        distribution, the squeeze or either gains are other objects than at the last tick
        (none is edited in place: a change replaces it). None if they are not float64 arrays
        of the dimensions the kernel's entry point reads them as (gains built without
        ImpedanceGains.from_values may hold anything): the reference decides."""
        assert tick_kernel is not None
        og, eg, obj = self.object_gains, self.ee_gains, self.obj
        squeeze_body = self._squeeze_body(body) if self.squeeze.pairs else _EMPTY
        key = self._constants_key
        if not (
            key
            and key[0] is obj
            and key[1] is body
            and key[2] is og
            and key[3] is eg
            and key[4] is squeeze_body
        ):
            distribution = body.body
            try:
                object_model, packed, impedances = tick_kernel.pack_constants(
                    obj.gravity_world,
                    obj.inertia_body,
                    body.r_body,
                    distribution.G,
                    distribution.G_pinv,
                    distribution.null_projector,
                    [og.m_des_inv, og.k_d, og.k_p, eg.m_des_inv, eg.k_d, eg.k_p],
                )
            except (TypeError, ValueError):  # gains of other shapes: the reference names them
                self._constants = None
            else:
                constants = (object_model, packed, squeeze_body, impedances)
                dims = (object_model.ndim, packed.ndim, squeeze_body.ndim, impedances.ndim)
                typed = dims == (2, 2, 1, 3) and all(
                    type(c) is np.ndarray and c.dtype is _FLOAT64 for c in constants
                )
                self._constants = constants if typed else None
            self._constants_key = (obj, body, og, eg, squeeze_body)
        return self._constants

    def _compiled_step(self, inp: ControllerInput) -> ControlOutput | None:  # noqa: PLR0911
        """step() through core.tick_kernel, or None where the kernel does not apply or cannot
        decide (see its module docstring): then nothing has changed and the reference runs.

        The kernel checks every shape and value it takes; what is checked here is what the
        estimator reads before the kernel runs, what the kernel does not cover, and the dtype
        and number of dimensions of every array the kernel's entry point reads that the
        controller did not make (Pinocchio's are float64 of fixed dimensions)."""
        assert tick_kernel is not None
        estimator, obj = self.estimator, self.obj
        exact = inp.contact_wrench_exact
        o, des, t = inp.object, inp.desired, inp.t
        # Each read once: what is checked is what the estimator and the kernel get.
        position, rotation, twist = o.position, o.rotation, o.twist
        des_position, des_rotation = des.position, des.rotation
        des_twist, des_accel = des.twist, des.accel
        mode = estimator.mode
        if mode is _EXACT:
            if exact is None:
                return None  # the reference names the missing exact contact wrench
        elif (
            estimator.filtered
            or estimator.object is not obj
            or not _sample_arrays(mode, position, rotation, twist, des_accel)
        ):
            return None
        if not ((type(t) is float or type(t) is np.float64) and math.isfinite(t)):
            return None
        # The kernel's entry point reads every array as native float64 of its signature's
        # dimensions, unchecked (tick_kernel.compile_for): the caller's arrays, checked.
        F = _FLOAT64
        try:
            if not (
                position.dtype is F
                and position.ndim == 1
                and rotation.dtype is F
                and rotation.ndim == 2
                and twist.dtype is F
                and twist.ndim == 1
                and des_position.dtype is F
                and des_position.ndim == 1
                and des_rotation.dtype is F
                and des_rotation.ndim == 2
                and des_twist.dtype is F
                and des_twist.ndim == 1
                and des_accel.dtype is F
                and des_accel.ndim == 1
                and (exact is None or (exact.dtype is F and exact.ndim == 1))
            ):
                return None
        except AttributeError:  # not an array: the reference names it
            return None
        body = self._body
        if not (body is not None and self.weight is None and self._body_unweighted):
            body = self._body_frame()  # else the kernel compares the grasps (GRASP_CHANGED)
            if body is None:
                return None
        arms, states, grasps = self.arms, inp.arms, self.grasps
        nvs = [a.nv for a in arms]
        layout = self._layout
        if layout is None or layout.nvs != nvs:  # the arms were replaced
            layout = self._layout = tick_kernel.Layout(nvs)
        n = layout.n

        # The kernel's per-arm arguments (tick_kernel.PER_ARM), a row per arm; the live
        # attributes and arrays, every tick (they may be replaced or edited at any time, as
        # for the reference).
        rows = []
        for arm, state, grasp in zip(arms, states, grasps, strict=True):
            q, qdot = state.q, state.qdot
            wrench, r = state.wrench_on_object, grasp.r_com_to_grasp_body
            R_grasp = grasp.rotation_object_to_grasp
            if not (type(q) is np.ndarray and type(qdot) is np.ndarray):
                return None
            if q.shape != arm._shape or qdot.shape != arm._shape:
                return None  # Pinocchio would refuse them: the reference names the arm
            try:
                if not (
                    q.dtype is F
                    and qdot.dtype is F
                    and wrench.dtype is F
                    and wrench.ndim == 1
                    and type(r) is np.ndarray  # as _body_frame takes it
                    and r.dtype is F
                    and r.ndim == 1
                    and R_grasp.dtype is F
                    and R_grasp.ndim == 2
                ):
                    return None
            except AttributeError:
                return None
            pose, jdot, J, H_inv, h = arm.pinocchio_terms(q, qdot)
            rows.append(
                (
                    wrench,
                    r,
                    R_grasp,
                    q,
                    qdot,
                    pose,
                    jdot,
                    J,
                    H_inv,
                    h,
                    arm._constants,  # rest_q, effort_limits, posture gains: see kernel_constants
                )
            )
        constants = self._kernel_constants(body)
        if constants is None:
            return None
        out = np.empty(layout.size)
        clipped = np.empty(layout.nv_total, dtype=bool)

        snapshot = estimator.state()
        sample = ObjectSample(t, position, rotation, twist)
        dt = 1.0
        if mode is _FD1:  # Eq. 20's difference in the kernel (no previous sample: zero)
            previous = estimator.begin_difference(sample)
            if previous is None:
                contact, accel = tick_kernel.CONTACT_EQ21, _ZEROS6
            else:
                contact, accel, dt = tick_kernel.CONTACT_EQ21_FD1, previous.twist, t - previous.t
        else:
            estimate = estimator.begin(sample, des_accel, self._accel_commanded_last)
            contact = tick_kernel.CONTACT_GIVEN if estimate is None else tick_kernel.CONTACT_EQ21
            accel = _ZEROS6 if estimate is None else estimate
        distribution = body.body
        try:
            if not (accel.dtype is F and accel.ndim == 1):  # the estimator's history
                raise TypeError
            status = layout.kernel(
                out,
                clipped,
                _LAW_CODES[self.law],
                contact,
                position,
                rotation,
                twist,
                des_position,
                des_rotation,
                des_twist,
                des_accel,
                _ZEROS6 if exact is None else exact,
                accel,
                dt,
                float(obj.mass),
                *constants,
                *zip(*rows, strict=True),  # a tuple per argument of PER_ARM, an entry per arm
            )
        except (AttributeError, TypeError):  # an argument of a type the kernel does not take
            status = tick_kernel.NOT_TYPED
        if status != tick_kernel.OK:
            estimator.restore(snapshot)
            if status == tick_kernel.GRASP_CHANGED:
                solved = self._body_frame()
                if solved is not None and solved is not body:
                    return self._compiled_step(inp)  # with the distribution solved again
            return None
        # Views of the buffer, laid out as tick_kernel.Layout says (slices: iterating a
        # reshaped array costs twice as much).
        a_obj = out[12:18]
        self._accel_commanded_last = a_obj
        if mode is _FD1:
            estimator.last_acceleration = out[tick_kernel.ACCEL_ESTIMATE : tick_kernel.OBJECT]
        arm_rows = out[tick_kernel.OBJECT : layout.efforts_at].reshape(4, n, 6)
        diagnostics = Diagnostics(
            out[0:6],
            out[6:12],
            a_obj,
            out[18:24],
            out[24:30],
            arm_rows[0],
            arm_rows[1],
            arm_rows[2],
            arm_rows[3],
            np.zeros(n),
            distribution.condition_number,
            distribution.regularization,
        )
        efforts, raw, saturated = [], [], []
        for effort_at, raw_at, joints_at in layout.arms:  # cheaper than three comprehensions
            efforts.append(out[effort_at])
            raw.append(out[raw_at])
            saturated.append(clipped[joints_at])
        return ControlOutput(efforts, raw, saturated, diagnostics)

    @staticmethod
    def _task_wrench(arm: ArmModel, terms: ArmTerms, accel_world: FloatArray) -> FloatArray:
        """Q_m = H~ x~_cmd'' + C~ in the arm's task axes, as a full 6-vector (zeros elsewhere)."""
        if arm.all_task_axes:
            Q_all: FloatArray = terms.task_inertia.dot(accel_world) + terms.task_bias
            return Q_all
        Q = np.zeros(6)
        Q[arm.task_axes] = terms.task_inertia @ accel_world[arm.task_axes] + terms.task_bias
        return Q


_LAW_CODES = (
    {}
    if tick_kernel is None
    else {
        Law.MIC: tick_kernel.LAW_MIC,
        Law.OIC: tick_kernel.LAW_OIC,
        Law.IMPEDANCE: tick_kernel.LAW_IMPEDANCE,
    }
)


def _sample_arrays(
    mode: EstimatorMode,
    position: object,
    rotation: object,
    twist: object,
    des_accel: object,
) -> bool:
    """The arrays the contact estimator in ``mode`` reads before the compiled tick are
    float64 numpy arrays of the right shapes (their values the kernel checks). In mode fd1 it
    reads none: the kernel takes the difference (the twist's dtype and dimensions are checked
    with the kernel's other arguments)."""
    if mode is _FD3:
        return _is_float64(twist, (6,))
    if mode is _DESIRED:
        return _is_float64(des_accel, (6,))
    if mode is _FD2:
        return _is_float64(position, (3,)) and _is_float64(rotation, (3, 3))
    return True


def _is_float64(x: object, shape: tuple[int, ...]) -> bool:
    """``x`` is a float64 numpy array of ``shape``."""
    return type(x) is np.ndarray and x.dtype is _FLOAT64 and x.shape == shape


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
