"""The controller's side of the compiled tick: what checks, packs and unpacks the arguments of
:mod:`~mic_controller.core.tick_kernel` for :class:`~mic_controller.core.laws.CooperativeController`.

The kernel's entry point reads every array it is given as the native float64 array of its
signature's dimensions, unchecked (``tick_kernel.compile_for``); it checks shapes and values
itself. What is checked here is the rest: what the contact estimator reads before the
kernel runs, what the kernel does not cover (a low-pass filtered estimator, an estimator
that models another object, a grasp distribution that is not solved in the body frame), and
the dtype and number of dimensions of every array the controller did not make. Where any
check fails, or the kernel says it cannot decide, :meth:`CompiledTick._compiled_step`
returns None with nothing changed and the controller's numpy reference (``laws.py``)
computes the tick.

:class:`CompiledTick` is a base class of the controller rather than an object it holds: a
tick calls the kernel through one method call, with no argument passed on that the
controller's attributes already hold; its annotations name what it reads of the controller.
Without numba (:data:`KERNEL_AVAILABLE` false) every tick takes the reference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mic_controller.core.arm_model import ArmModel
from mic_controller.core.controller_types import (
    ControllerInput,
    ControlOutput,
    Diagnostics,
    Grasp,
    Law,
    SqueezeSetpoint,
)
from mic_controller.core.estimator import (
    OBSERVER_SIZE,
    ContactEstimator,
    EstimatorMode,
    ObjectSample,
)
from mic_controller.core.grasp import BodyFrameDistribution
from mic_controller.core.impedance import ImpedanceGains
from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.validation import FloatArray

try:  # the compiled tick (numba); without it every tick takes the numpy reference
    from mic_controller.core import tick_kernel
except ImportError:  # pragma: no cover - numba is in requirements.lock
    tick_kernel = None  # type: ignore[assignment]

# Whether the compiled tick can run here (numba imported).
KERNEL_AVAILABLE = tick_kernel is not None

_FLOAT64 = np.dtype(np.float64)
# Enum members looked up once: an enum member is a slow attribute lookup, every tick.
_EXACT, _FD1, _FD2, _FD3 = (
    EstimatorMode.EXACT,
    EstimatorMode.FD1,
    EstimatorMode.FD2,
    EstimatorMode.FD3,
)
_DESIRED, _OBSERVER = EstimatorMode.DESIRED, EstimatorMode.OBSERVER
_EMPTY = np.zeros(0)
_ZEROS6 = np.zeros(6)
# The kernel's observer argument where the estimator is no observer (it reads none).
_NO_OBSERVER = np.zeros(OBSERVER_SIZE)


def compile_kernel(n_arms: int) -> None:
    """Compile the kernel for ``n_arms`` arms now (or load it from numba's cache), not at the
    first tick (tick_kernel.compile_for); nothing without numba."""
    if tick_kernel is not None:
        tick_kernel.compile_for(n_arms)


class CompiledTick:
    """The compiled tick, as a base class of CooperativeController (see the module docstring).

    The annotations below are the controller's settings and caches the compiled tick reads
    (CooperativeController declares and documents them); the three attributes with values
    are the adapter's own caches, kept between ticks.
    """

    arms: Sequence[ArmModel]
    obj: RigidObject
    grasps: Sequence[Grasp]
    object_gains: ImpedanceGains
    ee_gains: ImpedanceGains
    estimator: ContactEstimator
    law: Law
    weight: FloatArray | None
    squeeze: SqueezeSetpoint
    _accel_commanded_last: FloatArray
    _body: BodyFrameDistribution | None
    _body_unweighted: bool

    # Where the kernel's outputs lie, for the arms' numbers of joints it was made for.
    _layout: tick_kernel.Layout | None = None
    # The kernel's packed constants (_kernel_constants) and the objects they were packed from;
    # None when they are not what the kernel's entry point reads (see _kernel_constants).
    _constants_key: tuple[object, ...] = ()
    _constants: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None

    def _body_frame(self) -> BodyFrameDistribution | None:
        """Eq. 9 in the body frame, or None where it does not apply: CooperativeController's."""
        raise NotImplementedError

    def _squeeze_body(self, body: BodyFrameDistribution) -> FloatArray:
        """F_int (Eq. 11) in the body frame: CooperativeController's."""
        raise NotImplementedError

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
        observer = _NO_OBSERVER
        if mode is _FD1:  # Eq. 20's difference in the kernel (no previous sample: zero)
            previous = estimator.begin_difference(sample)
            if previous is None:
                contact, accel = tick_kernel.CONTACT_EQ21, _ZEROS6
            else:
                contact, accel, dt = tick_kernel.CONTACT_EQ21_FD1, previous.twist, t - previous.t
        elif mode is _OBSERVER:  # the observer's update in the kernel (its state committed below)
            since = estimator.begin_observer(sample)
            contact, accel, observer = (
                tick_kernel.CONTACT_OBSERVER,
                _ZEROS6,
                estimator.observer_state,
            )
            if since is None:
                contact = tick_kernel.CONTACT_OBSERVER_START
            else:
                dt = since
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
                observer,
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
        a_obj = out[tick_kernel.ACCEL_COMMANDED]
        self._accel_commanded_last = a_obj
        if mode is _FD1:
            estimator.last_acceleration = out[tick_kernel.ACCEL_ESTIMATE]
        elif mode is _OBSERVER:
            estimator.commit_observer(out[tick_kernel.OBSERVER_STATE])
        arm_rows = out[tick_kernel.OBJECT : layout.efforts_at].reshape(4, n, 6)
        diagnostics = Diagnostics(
            out[tick_kernel.OBJECT_ERROR],
            out[tick_kernel.OBJECT_ERROR_RATE],
            a_obj,
            out[tick_kernel.CONTACT_WRENCH],
            out[tick_kernel.OBJECT_WRENCH],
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
    float64 numpy arrays of the right shapes (their values the kernel checks). In modes fd1
    and observer it reads none: the kernel takes the difference or the observer's update (the
    arrays' dtypes and dimensions are checked with the kernel's other arguments)."""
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
