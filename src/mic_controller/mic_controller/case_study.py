"""The paper's case study (Moosavian & Papadopoulos 1998, Sec. IV), closed with the core's laws.

The plant (Fig. 1 of the paper) is a chain along the world x axis:

    F1 -> [m1] -k1,b1- [m2] -k2,b2- [m3] | wall at x_w

- m1 = 100 kg, the manipulator, is what the actuator pushes and what the encoder measures;
- m2 = 20 kg, the end-effector, behind the k1/b1 flexibility of the arm (20 Hz, delta = 0.2);
- m3 = 10 kg, the object, behind the k2/b2 flexibility (object, RCC, force sensor);
- the wall: f_c = k_w (x_w - x3) when x3 > x_w, else 0 (Eq. 23);
- the commanded force reaches m1 through the actuator filter of Eq. 22.

Eq. 22 in the paper's OCR reads w0^2 / (s^2 + 2 w0 s + w0^2), which would be a critically
damped pair, but the text calls it a "second-order Butterworth low-pass": the 2nd-order
Butterworth is H(s) = w0^2 / (s^2 + sqrt(2) w0 s + w0^2) (poles at w0 e^{+-j 3 pi / 4},
damping ratio 1/sqrt(2)); a radical sign is the kind of glyph OCR drops. We use the
Butterworth (``Plant.filter_zeta = 1/sqrt(2)``); ``filter_zeta = 1`` gives the literal reading.

The controller is the core's :class:`~mic_controller.core.laws.CooperativeController`, the
same object the ROS node runs, with the controller's view of m1 + m2 as the rigid 1-DOF
prismatic arm of ``config/urdf/prismatic_1dof.urdf`` (120 kg, frame ``ee`` 0.1 m ahead of
the joint coordinate). It sees what a real controller sees: the encoder of m1 (q = x1), the
k2 spring-damper force (the wrist force sensor: the force the end-effector applies on the
object), the object's motion (x3, x3'), and -- as in the paper's simulations -- the exact
contact force unless an estimator (Eq. 18-21) is asked for. It never sees x2.

The controller runs at 1 kHz with a zero-order hold. Between two switches of the contact the
plant with its filter is linear time-invariant, so each 1 ms step is integrated exactly by a
matrix exponential of the (state, 1, held force) system; a contact switch inside a step is
located by root finding on the exact solution and the step is continued in the other mode.
:func:`simulate` with ``integrator="radau"`` integrates the same equations with scipy's
implicit Radau IIA method and contact events instead, as an independent check.

Run ``python -m mic_controller.case_study --help``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
import time
import typing
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import linalg, optimize
from scipy.integrate import solve_ivp

from mic_controller.core.arm_model import ArmModel
from mic_controller.core.estimator import ContactEstimator, EstimatorMode, ObjectSample
from mic_controller.core.impedance import ImpedanceGains
from mic_controller.core.laws import (
    ArmState,
    ControllerInput,
    CooperativeController,
    Grasp,
    Law,
    NonFiniteEffortError,
    ObjectState,
)
from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.trajectory import ExponentialApproach
from mic_controller.core.validation import FloatArray

ComplexArray = NDArray[np.complex128]
Integrator = Literal["exact", "radau"]
Encoder = Literal["m1", "m2"]

URDF_NAME = "prismatic_1dof.urdf"
EE_FRAME = "ee"
# Object (m3) centre of mass to the end-effector's attachment point, body frame [m]: the EE
# sits 0.11 m behind the object's centre (the free length of k2).
GRASP_R_COM_TO_EE = (-0.11, 0.0, 0.0)
OBJECT_INERTIA = (1e-3, 1e-3, 1e-3)  # [kg m^2]: irrelevant to the 1-DOF motion along x

# Plant state z (8): x1, x2, x3 [m], x1', x2', x3' [m/s], F1 applied [N], F1 applied' [N/s].
X1, X2, X3, V1, V2, V3, F, FDOT = range(8)
N_STATE = 8
# The exact integrator's extended state: z, a constant 1 (spring free lengths, wall), and
# the held command u [N] (zero-order hold: constant over a control period).
ONE, U = 8, 9
N_EXT = 10

# Run diagnostics.
DIVERGENCE_LIMIT_M = 10.0  # a position beyond this [m]: the run stops, diverged
DEFLECTION_LIMIT_M = 0.5  # a spring (k1 or k2) deflected beyond this [m]: stops, diverged
SATURATION_LIMIT = 0.5  # effort clipped in more than this share of the window: diverged
OSCILLATION_THRESHOLD_N = 1.0  # contact force peak-to-peak below this [N]: "does not oscillate"
MIN_CROSSINGS = 4  # ... nor does a (detrended) force crossing its trend fewer times than this
MAX_SWITCHES_PER_STEP = 8
# The estimators --plot-estimators runs beside the loop (Eq. 20-21 and the alternatives).
OBSERVED_MODES = (
    EstimatorMode.FD1,
    EstimatorMode.FD2,
    EstimatorMode.DESIRED,
    EstimatorMode.COMMANDED,
)


# --------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Plant:
    """The physical system of Sec. IV, as the paper gives it.

    Masses [kg], stiffnesses [N/m], dampings [N s/m]; ``l1``, ``l2`` [m] are the free lengths
    of k1 and k2 (x2 - x1 and x3 - x2 at the initial condition, where both springs are free);
    ``x_w`` [m] the wall, ``k_w`` [N/m] its stiffness (Eq. 23); ``omega0`` [rad/s] and
    ``filter_zeta`` the actuator filter (Eq. 22), ``filtered=False`` applies the command
    directly; ``initial`` = (x1, x2, x3 [m], x1', x2', x3' [m/s]).
    """

    m1: float = 100.0
    m2: float = 20.0
    m3: float = 10.0
    k1: float = 2.6e5
    b1: float = 325.0
    k2: float = 2.0e4
    b2: float = 100.0
    x_w: float = 0.7
    k_w: float = 1.0e5
    l1: float = 0.1
    l2: float = 0.11
    omega0: float = 30.0
    filter_zeta: float = 1.0 / math.sqrt(2.0)
    filtered: bool = True
    initial: tuple[float, float, float, float, float, float] = (-0.2, -0.1, 0.01, 0.0, 0.0, 0.0)

    def initial_state(self) -> FloatArray:
        """z(0) (8): the paper's initial condition, the filter at rest."""
        z = np.zeros(N_STATE)
        z[:6] = self.initial
        return z


@dataclass(frozen=True)
class Gains:
    """The controller's designated impedance (the same on the object and the end-effector):
    m_des [kg], k_p [N/m], k_d [N s/m]."""

    m_des: float = 100.0
    k_p: float = 100.0
    k_d: float = 700.0


@dataclass(frozen=True)
class CaseStudy:
    """One simulation: law, plant, gains, estimator mode, duration [s], control rate [Hz].

    ``window`` [s] is where the steady oscillation is measured (default 7-10 s, or the last
    30 % of a shorter run). ``encoder`` says which mass the joint encoder is on: ``m1`` (the
    actuated mass, as on a real arm) or ``m2`` (a what-if used to show which coordinate the
    paper's MIC formula feeds back). ``arm_mass`` [kg] overrides the controller's rigid arm
    mass (the URDF's 120 kg = m1 + m2) for the same what-if.
    """

    law: Law = Law.MIC
    plant: Plant = field(default_factory=Plant)
    gains: Gains = field(default_factory=Gains)
    estimator: EstimatorMode = EstimatorMode.EXACT
    duration: float = 10.0
    rate_hz: float = 1000.0
    window: tuple[float, float] | None = None
    encoder: Encoder = "m1"
    arm_mass: float | None = None
    urdf_path: Path | None = None

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate_hz

    @property
    def measurement_window(self) -> tuple[float, float]:
        """The window [s] of the oscillation metrics."""
        if self.window is not None:
            return self.window
        if self.duration >= 10.0:
            return (7.0, 10.0)
        return (0.7 * self.duration, self.duration)


# --------------------------------------------------------------------------------------
# The plant: Eq. 22-23 and the three-mass chain
# --------------------------------------------------------------------------------------
def contact_force(x3: float, plant: Plant, in_contact: bool) -> float:
    """f_c [N] on the object (Eq. 23): k_w (x_w - x3) in contact, else 0 (negative: it pushes back)."""
    return plant.k_w * (plant.x_w - x3) if in_contact else 0.0


def sensor_force(z: FloatArray, plant: Plant) -> float:
    """The force [N] the end-effector applies on the object: the k2/b2 spring-damper, which the
    wrist force sensor measures (positive pushes the object towards +x)."""
    return float(plant.k2 * (z[X2] + plant.l2 - z[X3]) + plant.b2 * (z[V2] - z[V3]))


def plant_derivative(z: FloatArray, command: float, plant: Plant, in_contact: bool) -> FloatArray:
    """z' of the plant for the held command ``command`` [N] (the filter's input).

    m1 x1'' = F1 + k1 (x2 - x1 - l1) + b1 (x2' - x1')
    m2 x2'' = -k1 (x2 - x1 - l1) - b1 (x2' - x1') - f_e
    m3 x3'' = f_e + f_c                                         (f_c of Eq. 23)
    F1'' = w0^2 (u - F1) - 2 zeta w0 F1'                        (Eq. 22: Butterworth for zeta = 1/sqrt 2)

    with f_e = k2 (x2 + l2 - x3) + b2 (x2' - x3') and F1 the filter output (or u itself when
    the plant is not filtered).
    """
    p = plant
    f_k1 = p.k1 * (z[X2] - z[X1] - p.l1) + p.b1 * (z[V2] - z[V1])
    f_e = sensor_force(z, p)
    applied = z[F] if p.filtered else command
    dz = np.empty(N_STATE)
    dz[X1:V1] = z[V1:F]
    dz[V1] = (applied + f_k1) / p.m1
    dz[V2] = (-f_k1 - f_e) / p.m2
    dz[V3] = (f_e + contact_force(float(z[X3]), p, in_contact)) / p.m3
    dz[F] = z[FDOT]
    dz[FDOT] = p.omega0**2 * (command - z[F]) - 2.0 * p.filter_zeta * p.omega0 * z[FDOT]
    return dz


def extended_matrix(plant: Plant, in_contact: bool) -> FloatArray:
    """A_ext (10 x 10) with y' = A_ext y for y = (z, 1, u) and u held: the plant is affine in
    (z, u) in each contact mode, so the columns are exact differences of :func:`plant_derivative`."""
    base = np.zeros(N_STATE)
    f0 = plant_derivative(base, 0.0, plant, in_contact)
    A = np.zeros((N_EXT, N_EXT))
    for j in range(N_STATE):
        unit = np.zeros(N_STATE)
        unit[j] = 1.0
        A[:N_STATE, j] = plant_derivative(unit, 0.0, plant, in_contact) - f0
    A[:N_STATE, ONE] = f0
    A[:N_STATE, U] = plant_derivative(base, 1.0, plant, in_contact) - f0
    return A


def expm_taylor(M: FloatArray) -> FloatArray:
    """exp(M) by scaling and squaring with a degree-16 Taylor polynomial.

    For the small matrices here (||A h||_1 <= 20) it is accurate to rounding and, unlike
    ``scipy.linalg.expm``, takes the same few microseconds for every h (scipy's takes up to
    milliseconds for some); tests/test_case_study.py checks it against scipy."""
    norm = float(np.linalg.norm(M, 1))
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    X = M / 2.0**squarings
    result = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for k in range(1, 17):
        term = term @ X / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


class ExactPropagator:
    """Exact integration of the plant over one zero-order-hold step, contact switches included."""

    def __init__(self, plant: Plant, dt: float) -> None:
        self.plant = plant
        self.dt = dt
        self._A = {mode: extended_matrix(plant, mode) for mode in (False, True)}
        self._phi = {mode: linalg.expm(self._A[mode] * dt) for mode in (False, True)}

    def _flow(self, y: FloatArray, mode: bool, h: float) -> FloatArray:
        phi = self._phi[mode] if h == self.dt else expm_taylor(self._A[mode] * h)
        return np.asarray(phi @ y, dtype=np.float64)

    def step(
        self, z: FloatArray, command: float, in_contact: bool
    ) -> tuple[FloatArray, bool, list[tuple[float, bool]]]:
        """z after one control period with ``command`` [N] held, the contact mode at its end,
        and the switches inside it as (time from the step's start [s], now in contact)."""
        x_w = self.plant.x_w
        y = np.concatenate([z, [1.0, command]])
        mode, elapsed = in_contact, 0.0
        switches: list[tuple[float, bool]] = []
        for _ in range(MAX_SWITCHES_PER_STEP):
            remaining = self.dt - elapsed
            y_end = self._flow(y, mode, remaining)
            if (y_end[X3] > x_w) == mode:
                return y_end[:N_STATE], mode, switches

            # The first time x3 crosses x_w on the exact solution of this mode.
            def gap(s: float, y0: FloatArray = y, m: bool = mode) -> float:
                return float(self._flow(y0, m, s)[X3] - x_w)

            lo = 0.0
            if (gap(lo) > 0.0) != mode:  # just switched: start where the new mode holds
                grid = np.linspace(0.0, remaining, 17)[1:]
                inside = [s for s in grid if (gap(float(s)) > 0.0) == mode]
                if not inside:  # grazing: the other mode holds from here on
                    mode = not mode
                    switches.append((elapsed, mode))
                    continue
                lo = float(inside[0])
            s = float(optimize.brentq(gap, lo, remaining, xtol=1e-13, rtol=1e-15))
            y = self._flow(y, mode, s)
            elapsed += s
            mode = not mode
            switches.append((elapsed, mode))
        return self._flow(y, mode, self.dt - elapsed)[:N_STATE], mode, switches


class RadauPropagator:
    """The same step with scipy's implicit Radau IIA (order 5) and terminal contact events:
    an independent check of :class:`ExactPropagator`."""

    def __init__(self, plant: Plant, dt: float, rtol: float = 1e-10, atol: float = 1e-12) -> None:
        self.plant = plant
        self.dt = dt
        self.rtol = rtol
        self.atol = atol
        self._jac = {
            mode: extended_matrix(plant, mode)[:N_STATE, :N_STATE] for mode in (False, True)
        }

    def step(
        self, z: FloatArray, command: float, in_contact: bool
    ) -> tuple[FloatArray, bool, list[tuple[float, bool]]]:
        """As :meth:`ExactPropagator.step`."""
        plant = self.plant
        mode, t = in_contact, 0.0
        switches: list[tuple[float, bool]] = []
        state = z.copy()
        for _ in range(MAX_SWITCHES_PER_STEP):

            def rhs(_t: float, x: FloatArray, m: bool = mode) -> FloatArray:
                return plant_derivative(x, command, plant, m)

            def wall(_t: float, x: FloatArray) -> float:
                return float(x[X3] - plant.x_w)

            wall.terminal = True  # type: ignore[attr-defined]
            wall.direction = -1.0 if mode else 1.0  # type: ignore[attr-defined]
            sol = solve_ivp(
                rhs,
                (t, self.dt),
                state,
                method="Radau",
                rtol=self.rtol,
                atol=self.atol,
                jac=self._jac[mode],
                events=wall,
            )
            state = np.asarray(sol.y[:, -1], dtype=np.float64)
            if sol.status != 1:  # reached the end of the step
                return state, mode, switches
            t = float(sol.t_events[0][0])
            mode = not mode
            switches.append((t, mode))
            if self.dt - t <= 1e-12:
                return state, mode, switches
        return state, mode, switches


# --------------------------------------------------------------------------------------
# The controller: the core's law, seeing what a real controller sees
# --------------------------------------------------------------------------------------
def default_urdf_path() -> Path:
    """``config/urdf/prismatic_1dof.urdf`` of the repository this module lives in."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "config" / "urdf" / URDF_NAME
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"cannot find config/urdf/{URDF_NAME} above {here}")


def arm_model(urdf_path: Path | None = None, mass: float | None = None) -> ArmModel:
    """The controller's rigid 1-DOF prismatic arm (task axis: world x, no gravity along it).

    ``mass`` [kg] replaces the URDF's carriage mass (a what-if; the URDF says m1 + m2)."""
    path = default_urdf_path() if urdf_path is None else urdf_path
    if mass is None:
        return ArmModel(path, EE_FRAME, task_axes=[0], gravity_world=np.zeros(3))
    text, count = re.subn(
        r'<mass value="[^"]*"/>', f'<mass value="{mass!r}"/>', path.read_text(), count=1
    )
    if count != 1:
        raise ValueError(f"{path}: no <mass value=.../> to replace")
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / URDF_NAME
        copy.write_text(text)
        return ArmModel(copy, EE_FRAME, task_axes=[0], gravity_world=np.zeros(3))


def build_controller(
    study: CaseStudy, estimator: EstimatorMode | None = None
) -> CooperativeController:
    """The core's controller for the case study (object and end-effector gains equal, Eq. 14)."""
    obj = RigidObject.create(study.plant.m3, OBJECT_INERTIA, gravity_world=np.zeros(3))
    g = study.gains
    gains = ImpedanceGains.from_values(g.m_des, g.k_d, g.k_p)
    mode = study.estimator if estimator is None else estimator
    return CooperativeController(
        arms=[arm_model(study.urdf_path, study.arm_mass)],
        obj=obj,
        grasps=[Grasp.create(GRASP_R_COM_TO_EE)],
        object_gains=gains,
        ee_gains=gains,
        estimator=ContactEstimator(obj, mode, sample_rate_hz=study.rate_hz),
        law=study.law,
    )


def trajectory() -> ExponentialApproach:
    """x3_des = 1 - e^-t [m] (Sec. IV)."""
    return ExponentialApproach([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0)


def _vec6(x: float) -> FloatArray:
    v = np.zeros(6)
    v[0] = x
    return v


def controller_input(
    t: float,
    z: FloatArray,
    plant: Plant,
    in_contact: bool,
    desired: ExponentialApproach,
    encoder: Encoder = "m1",
) -> ControllerInput:
    """What the controller measures at time ``t`` [s]: encoder, wrist force, object motion and
    the exact contact force. ``encoder="m1"``: q = x1 (the joint coordinate; the URDF puts the
    end-effector frame l1 ahead of it); ``"m2"``: the what-if q = x2 - l1."""
    q, qdot = (z[X1], z[V1]) if encoder == "m1" else (z[X2] - plant.l1, z[V2])
    return ControllerInput(
        t=t,
        object=ObjectState(_vec6(float(z[X3]))[:3], np.eye(3), _vec6(float(z[V3]))),
        arms=[ArmState(np.array([q]), np.array([qdot]), _vec6(sensor_force(z, plant)))],
        desired=desired.sample(t),
        contact_wrench_exact=_vec6(contact_force(float(z[X3]), plant, in_contact)),
    )


# --------------------------------------------------------------------------------------
# Simulation
# --------------------------------------------------------------------------------------
def _physical(z: FloatArray, plant: Plant) -> bool:
    """False once the state is non-finite, a position exceeds ``DIVERGENCE_LIMIT_M`` or a
    spring is deflected by more than ``DEFLECTION_LIMIT_M`` (the model means nothing there)."""
    if not np.all(np.isfinite(z)) or np.max(np.abs(z[:3])) > DIVERGENCE_LIMIT_M:
        return False
    d1 = abs(z[X2] - z[X1] - plant.l1)
    d2 = abs(z[X3] - z[X2] - plant.l2)
    return bool(max(d1, d2) <= DEFLECTION_LIMIT_M)


@dataclass
class Run:
    """One simulated run, sampled at the control ticks (and the final time).

    t [s] (N); state (N x 8), see ``X1 .. FDOT``; command u [N] the controller's output held
    from each tick; applied [N] the force on m1 (filter output); contact_force [N] (Eq. 23);
    contact_force_estimate [N] the controller's F_c_hat; x3_des [m]; saturated: the effort
    was clipped; observers: F_c_hat [N] of extra estimators run beside the loop, by mode;
    contact_changes: (t [s], now in contact); diverged: the run was stopped.
    """

    study: CaseStudy
    t: FloatArray
    state: FloatArray
    command: FloatArray
    applied: FloatArray
    contact_force: FloatArray
    contact_force_estimate: FloatArray
    x3_des: FloatArray
    saturated: NDArray[np.bool_]
    observers: dict[str, FloatArray]
    contact_changes: list[tuple[float, bool]]
    diverged: bool
    wall_time_s: float

    @property
    def error(self) -> FloatArray:
        """Object tracking error x3_des - x3 [m] (Fig. 4a)."""
        return np.asarray(self.x3_des - self.state[:, X3], dtype=np.float64)


def simulate(
    study: CaseStudy,
    integrator: Integrator = "exact",
    observers: Sequence[EstimatorMode] = (),
) -> Run:
    """Close the loop of ``study`` for its duration at its control rate (zero-order hold).

    ``observers``: estimator modes run beside the loop (on the same measurements, not fed
    back), to compare their F_c_hat with the true contact force.
    """
    started = time.perf_counter()
    plant, dt = study.plant, study.dt
    controller = build_controller(study)
    desired = trajectory()
    propagate = (ExactPropagator if integrator == "exact" else RadauPropagator)(plant, dt)
    watchers = {
        m.value: ContactEstimator(controller.obj, m, sample_rate_hz=study.rate_hz)
        for m in observers
    }
    n = round(study.duration * study.rate_hz)
    t = np.arange(n + 1, dtype=np.float64) * dt
    states = np.full((n + 1, N_STATE), np.nan)
    command = np.full(n + 1, np.nan)
    estimate = np.full(n + 1, np.nan)
    fc = np.full(n + 1, np.nan)
    x3_des = np.full(n + 1, np.nan)
    saturated = np.zeros(n + 1, dtype=bool)
    watched = {name: np.full(n + 1, np.nan) for name in watchers}
    z = plant.initial_state()
    in_contact = bool(z[X3] > plant.x_w)
    changes: list[tuple[float, bool]] = []
    accel_commanded_last = np.zeros(6)
    diverged = False
    last = n
    for k in range(n + 1):
        states[k] = z
        fc[k] = contact_force(float(z[X3]), plant, in_contact)
        inp = controller_input(float(t[k]), z, plant, in_contact, desired, study.encoder)
        x3_des[k] = inp.desired.position[0]
        try:
            out = controller.step(inp)
        except NonFiniteEffortError:
            diverged, last = True, k
            break
        command[k] = out.efforts[0][0]
        saturated[k] = out.any_saturated
        estimate[k] = out.diagnostics.contact_wrench_estimated[0]
        if watchers:
            sample = ObjectSample(inp.t, inp.object.position, inp.object.rotation, inp.object.twist)
            net = controller.distribution(inp.object.rotation)[1].G @ inp.arms[0].wrench_on_object
            for name, watcher in watchers.items():
                watched[name][k] = watcher.estimate(
                    sample, net, inp.desired.accel, accel_commanded_last, inp.contact_wrench_exact
                )[0]
            accel_commanded_last = out.diagnostics.object_accel_commanded
        if k == n:
            break
        z, in_contact, switches = propagate.step(z, float(command[k]), in_contact)
        changes.extend((float(t[k]) + s, m) for s, m in switches)
        if not _physical(z, plant):  # record where it went, and stop
            diverged, last = True, k + 1
            states[last] = z
            fc[last] = contact_force(float(z[X3]), plant, in_contact)
            x3_des[last] = desired.sample(float(t[last])).position[0]
            command[last] = command[k]
            break
    keep = slice(0, last + 1)
    cmd = command[keep]
    applied = states[keep, F] if plant.filtered else cmd
    return Run(
        study=study,
        t=t[keep],
        state=states[keep],
        command=cmd,
        applied=np.asarray(applied, dtype=np.float64),
        contact_force=fc[keep],
        contact_force_estimate=estimate[keep],
        x3_des=x3_des[keep],
        saturated=saturated[keep],
        observers={name: v[keep] for name, v in watched.items()},
        contact_changes=changes,
        diverged=diverged,
        wall_time_s=time.perf_counter() - started,
    )


# --------------------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Metrics:
    """What the case study reports of a run (the keys of ``--json``).

    t_contact_s: first time x3 > x_w (None: never); e_final_m: x3_des - x3 at the end;
    fc_min_n: most negative contact force; fc_pp_n: its peak-to-peak in the window;
    osc_freq_hz: dominant frequency of the contact force in the window (None below
    ``OSCILLATION_THRESHOLD_N`` peak-to-peak, or with fewer than two periods in the window,
    see :func:`dominant_frequency`); f_applied_max_n: largest |applied force| on m1
    (the filter's output); diverged: the run was stopped (non-finite state, a position beyond
    ``DIVERGENCE_LIMIT_M``, a spring deflected beyond ``DEFLECTION_LIMIT_M``) or held only by
    effort saturation (clipped in more than ``SATURATION_LIMIT`` of the window).

    The rest is context: t_contact_last_s (start of the contact that lasts to the end, None
    if out of contact at the end), contacts (times contact was made), contacts_in_window,
    e_pp_m (error peak-to-peak in the window), fc_final_n, saturated_fraction (of all ticks),
    wall_time_s.
    """

    law: str
    estimator: str
    t_contact_s: float | None
    e_final_m: float
    fc_min_n: float
    fc_pp_n: float
    osc_freq_hz: float | None
    f_applied_max_n: float
    diverged: bool
    window_s: tuple[float, float]
    t_contact_last_s: float | None
    contacts: int
    contacts_in_window: int
    e_pp_m: float
    fc_final_n: float
    saturated_fraction: float
    wall_time_s: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        out = {k: _json_number(v) for k, v in asdict(self).items()}
        out["window_s"] = list(self.window_s)
        return out


def _json_number(value: Any) -> Any:
    """NaN and infinities are not JSON: None instead."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _detrended(signal: FloatArray) -> FloatArray:
    """``signal`` minus its least-squares straight line (a slow drift is not an oscillation)."""
    n = np.arange(len(signal), dtype=np.float64)
    slope, offset = np.polyfit(n, signal, 1)
    return np.asarray(signal - (slope * n + offset), dtype=np.float64)


def dominant_frequency(signal: FloatArray, dt: float) -> float | None:
    """Frequency [Hz] of the largest spectral peak of ``signal`` sampled every ``dt`` [s]
    (linear trend removed, Hann window, zero-padded to refine the peak), or None when the
    detrended signal crosses zero fewer than ``MIN_CROSSINGS`` times (under two periods in
    the record: a drift, not an oscillation)."""
    x = _detrended(signal)
    if int(np.count_nonzero(np.diff(np.signbit(x)))) < MIN_CROSSINGS:
        return None
    x = x * np.hanning(len(x))
    n_fft = max(1 << 16, 1 << (math.ceil(math.log2(len(x))) + 2))
    spectrum = np.abs(np.fft.rfft(x, n_fft))
    freqs = np.fft.rfftfreq(n_fft, dt)
    spectrum[freqs < 2.0 / (len(x) * dt)] = 0.0
    return float(freqs[int(np.argmax(spectrum))])


def metrics(run: Run) -> Metrics:
    """The metrics of ``run`` over its study's measurement window."""
    study = run.study
    a, b = study.measurement_window
    inside = (run.t >= a - 1e-9) & (run.t <= b + 1e-9)
    fc_w = run.contact_force[inside]
    has_window = fc_w.size > 0
    fc_pp = float(np.ptp(fc_w)) if has_window else float("nan")
    changes = list(run.contact_changes)
    if run.state[0, X3] > study.plant.x_w:
        changes.insert(0, (0.0, True))
    entering = [s for s, now in changes if now]
    in_contact_at_end = bool(changes) and changes[-1][1]
    osc = None
    if fc_w.size > 8 and fc_pp >= OSCILLATION_THRESHOLD_N:
        osc = dominant_frequency(fc_w, study.dt)
    err = run.error
    saturated_in_window = float(np.mean(run.saturated[inside])) if has_window else 0.0
    return Metrics(
        law=study.law.value,
        estimator=study.estimator.value,
        t_contact_s=entering[0] if entering else None,
        e_final_m=float(err[-1]),
        fc_min_n=float(np.nanmin(run.contact_force)),
        fc_pp_n=fc_pp,
        osc_freq_hz=osc,
        f_applied_max_n=float(np.max(np.abs(run.applied[np.isfinite(run.applied)]))),
        diverged=run.diverged or saturated_in_window > SATURATION_LIMIT,
        window_s=(a, b),
        t_contact_last_s=entering[-1] if in_contact_at_end else None,
        contacts=len(entering),
        contacts_in_window=sum(1 for s in entering if a <= s <= b),
        e_pp_m=float(np.ptp(err[inside])) if has_window else float("nan"),
        fc_final_n=float(run.contact_force[-1]),
        saturated_fraction=float(np.mean(run.saturated)),
        wall_time_s=run.wall_time_s,
    )


# --------------------------------------------------------------------------------------
# Linear analysis: the closed loop built from the same controller, linearized numerically
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinearModel:
    """The closed loop z' = A z + c in one contact mode (exact contact force, continuous time).

    gain: du/dz [N/m, N s/m, ...] of the controller (8); A (n x n, n = 8 with the filter,
    6 without); eigenvalues [1/s]; sum_of_roots = trace A [1/s]; sampled_radius: spectral
    radius of the 1 kHz zero-order-hold loop (< 1: stable as sampled).
    """

    law: str
    in_contact: bool
    filtered: bool
    gain: FloatArray
    A: FloatArray
    eigenvalues: ComplexArray
    sum_of_roots: float
    max_real_part: float
    sampled_radius: float

    @property
    def stable(self) -> bool:
        """All continuous-time roots in the open left half-plane."""
        return self.max_real_part < 0.0


def controller_gain(study: CaseStudy, in_contact: bool, step: float = 1e-4) -> FloatArray:
    """du/dz (8) of the core's controller, by central differences of its output.

    The law is affine in the measurements for this 1-DOF system (constant H~, no C~), so the
    differences are exact up to rounding. The contact force given to the controller is that
    of Eq. 23 in the mode ``in_contact``, so its feedback is part of the gain.
    """
    controller = build_controller(study, EstimatorMode.EXACT)
    desired = trajectory()
    plant = study.plant
    z0 = plant.initial_state()
    z0[:3] += plant.x_w + (1e-3 if in_contact else -1e-2) - z0[X3]  # x3 on the mode's side
    t0 = 5.0

    def u(z: FloatArray) -> float:
        controller.reset()
        out = controller.step(controller_input(t0, z, plant, in_contact, desired, study.encoder))
        return float(out.efforts_unsaturated[0][0])

    gain = np.zeros(N_STATE)
    for j in range(N_STATE):
        dz = np.zeros(N_STATE)
        dz[j] = step
        gain[j] = (u(z0 + dz) - u(z0 - dz)) / (2.0 * step)
    return gain


def linearize(study: CaseStudy, in_contact: bool, filtered: bool | None = None) -> LinearModel:
    """The closed loop of ``study`` in one contact mode, with or without the actuator filter."""
    plant = study.plant if filtered is None else replace(study.plant, filtered=filtered)
    gain = controller_gain(replace(study, plant=plant), in_contact)
    A_ext = extended_matrix(plant, in_contact)
    A = A_ext[:N_STATE, :N_STATE] + np.outer(A_ext[:N_STATE, U], gain)
    A_ext_cl = A_ext.copy()
    if not plant.filtered:
        keep = list(range(6))  # the filter states are not in the loop
        A = A[np.ix_(keep, keep)]
    else:
        keep = list(range(N_STATE))
    # Sampled loop: z_{k+1} = Phi z_k + Gamma u_k, u_k = gain . z_k (+ constants).
    phi = linalg.expm(A_ext_cl * study.dt)
    sampled = phi[:N_STATE, :N_STATE] + np.outer(phi[:N_STATE, U], gain)
    sampled = sampled[np.ix_(keep, keep)]
    eig = np.linalg.eigvals(A).astype(np.complex128)
    return LinearModel(
        law=study.law.value,
        in_contact=in_contact,
        filtered=plant.filtered,
        gain=gain,
        A=A,
        eigenvalues=eig[np.argsort(-eig.real)],
        sum_of_roots=float(np.trace(A)),
        max_real_part=float(np.max(eig.real)),
        sampled_radius=float(np.max(np.abs(np.linalg.eigvals(sampled)))),
    )


def paper_sum_of_roots_oic(plant: Plant) -> float:
    """Sec. IV: sum s_i (OIC) = -((m1 + m2) m3 b1 + (m2 + m3) m1 b2) / (m1 m2 m3) [1/s]."""
    p = plant
    return -((p.m1 + p.m2) * p.m3 * p.b1 + (p.m2 + p.m3) * p.m1 * p.b2) / (p.m1 * p.m2 * p.m3)


def paper_sum_of_roots_mic(plant: Plant, gains: Gains) -> float:
    """Sec. IV: sum s_i (MIC) = -(m1 m2 m3 k_d + m_des (m1 + m2) m3 b1 + m_des (m2 + m3) m1 b2)
    / (m_des m1 m2 m3) [1/s], i.e. the OIC sum - k_d / m_des."""
    p, g = plant, gains
    num = (
        p.m1 * p.m2 * p.m3 * g.k_d
        + g.m_des * (p.m1 + p.m2) * p.m3 * p.b1
        + g.m_des * (p.m2 + p.m3) * p.m1 * p.b2
    )
    return -num / (g.m_des * p.m1 * p.m2 * p.m3)


def derived_sum_of_roots(study: CaseStudy, filtered: bool) -> float:
    """The sum of the roots [1/s] the closed loop must have, derived by hand.

    The characteristic polynomial is m1 m2 m3 s^6 + a5 s^5 + ..., and the sum of the roots
    is -a5 / (m1 m2 m3) = trace A. The plant gives a5 = (m1 + m2) m3 b1 + (m2 + m3) m1 b2 (the
    OIC formula). OIC feeds back only x3, x3' (and f_c(x3)), whose transfer from F1 has
    relative degree 4: no s^5 term. MIC's end-effector impedance adds
    -H~ k_d / m_des x~' to F1; if x~ is measured on m1 (the encoder), that is a velocity
    feedback on the actuated mass itself and adds H~ k_d m2 m3 / m_des to a5, i.e.
    -H~ k_d / (m_des m1) to the sum; measured on m2 it has relative degree 2 and adds
    nothing. The paper's formula, -k_d / m_des, is therefore the encoder (x1) feedback with
    H~ = m1. The actuator filter puts the force two integrators further away: every
    feedback term drops out of a5 and the filter adds its own -2 zeta w0.
    """
    p = study.plant
    base = paper_sum_of_roots_oic(p)
    if filtered:
        return base - 2.0 * p.filter_zeta * p.omega0
    if study.law is Law.OIC or study.encoder == "m2":
        return base
    h = arm_model(study.urdf_path, study.arm_mass).compute([0.0], [0.0]).task_inertia[0, 0]
    return base - float(h) * study.gains.k_d / (study.gains.m_des * p.m1)


# --------------------------------------------------------------------------------------
# Plot: the layout of Fig. 4
# --------------------------------------------------------------------------------------
def _pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend, imported on first use (most runs draw nothing)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def plot_runs(runs: Sequence[Run], path: Path) -> None:
    """Fig. 4's layout: (a) tracking error, (b) applied force, (c) contact force against
    time, one column per run (MIC left, OIC right when both are given), same scales."""
    plt = _pyplot()
    cols = len(runs)
    fig, axes = plt.subplots(3, cols, figsize=(5.5 * cols, 8.0), sharex=True, squeeze=False)
    rows: list[tuple[str, str, Callable[[Run], FloatArray]]] = [
        ("(a) object tracking error", "x3_des - x3 [m]", lambda r: r.error),
        ("(b) applied controlling force", "F1 (filtered) [N]", lambda r: r.applied),
        ("(c) contact force", "f_c [N]", lambda r: r.contact_force),
    ]
    for c, run in enumerate(runs):
        m = metrics(run)
        name = run.study.law.value.upper()
        for r, (title, label, series) in enumerate(rows):
            ax = axes[r, c]
            ax.plot(run.t, series(run), lw=1.0)
            ax.set_title(f"{name}: {title}", fontsize=10)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        if m.t_contact_s is not None:
            ax = axes[2, c]
            ax.axvline(m.t_contact_s, color="gray", ls=":", lw=1.0)
            ax.text(
                0.98,
                0.06,
                f"first contact {m.t_contact_s:.2f} s (dotted)",
                transform=ax.transAxes,
                ha="right",
                fontsize=8,
                color="dimgray",
            )
        axes[2, c].set_xlabel("time [s]")
    for r in range(3):  # same scale left and right, as in the paper's figure
        lo = min(ax.get_ylim()[0] for ax in axes[r])
        hi = max(ax.get_ylim()[1] for ax in axes[r])
        for ax in axes[r]:
            ax.set_ylim(lo, hi)
    if runs:
        st = runs[0].study
        pl, g = st.plant, st.gains
        actuator = f"filter zeta {pl.filter_zeta:.3g}" if pl.filtered else "no filter"
        fig.suptitle(
            "Sec. IV case study, Fig. 4 layout: "
            f"m_des {g.m_des:g} kg, k_p {g.k_p:g} N/m, k_d {g.k_d:g} N s/m; "
            f"k2 {pl.k2:g} N/m, b2 {pl.b2:g} N s/m; {actuator}; f_c {st.estimator.value}",
            fontsize=11,
        )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_estimates(run: Run, path: Path, span: float = 0.5) -> None:
    """The observers' F_c_hat (Eq. 21) against the true contact force, from first contact
    for ``span`` [s]: top the forces, bottom the estimation errors."""
    plt = _pyplot()
    m = metrics(run)
    start = 0.0 if m.t_contact_s is None else m.t_contact_s - 0.05
    inside = (run.t >= start) & (run.t <= start + span)
    t = run.t[inside]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True)
    top.plot(t, run.contact_force[inside], color="black", lw=2.0, label="true f_c")
    for name, values in run.observers.items():
        top.plot(t, values[inside], lw=1.0, label=f"F_c_hat, {name}")
        bottom.plot(t, values[inside] - run.contact_force[inside], lw=1.0, label=name)
    top.set_ylabel("contact force [N]")
    top.set_title(f"{run.study.law.value.upper()}: contact-force estimates at the first impact")
    top.legend(fontsize=8)
    bottom.set_ylabel("estimate - true [N]")
    bottom.set_xlabel("time [s]")
    bottom.legend(fontsize=8)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------
def _positive(text: str) -> float:
    value = _number(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def _non_negative(text: str) -> float:
    value = _number(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _laws(text: str) -> list[Law]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    try:
        laws = [Law.parse(n) for n in names]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if not laws or len(set(laws)) != len(laws):
        raise argparse.ArgumentTypeError(
            f"expected distinct laws like 'mic' or 'mic,oic', got {text!r}"
        )
    return laws


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad argument is one line on stderr (no usage block), exit status 2."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m mic_controller.case_study``."""
    p = _Parser(
        prog="python -m mic_controller.case_study",
        description="The paper's Sec. IV case study (1-DOF arm, flexible end-effector and object, "
        "wall) closed with the core's MIC/OIC laws; prints its metrics.",
    )
    p.add_argument(
        "--law",
        type=_laws,
        default=[Law.MIC],
        help="mic, oic, impedance, or a comma list (mic,oic)",
    )
    p.add_argument("--duration", type=_positive, default=10.0, help="simulated time [s] (10)")
    modes = [m.value for m in EstimatorMode]
    p.add_argument(
        "--estimator", choices=modes, default="exact", help="contact-force estimate (exact)"
    )
    p.add_argument("--m-des", type=_positive, default=100.0, help="desired mass [kg] (100)")
    p.add_argument("--kp", type=_non_negative, default=100.0, help="stiffness gain [N/m] (100)")
    p.add_argument("--kd", type=_non_negative, default=700.0, help="damping gain [N s/m] (700)")
    p.add_argument("--b2", type=_non_negative, default=100.0, help="object damping [N s/m] (100)")
    p.add_argument("--k2", type=_positive, default=2.0e4, help="object stiffness [N/m] (2e4)")
    p.add_argument(
        "--no-filter", action="store_true", help="apply the command without the Eq. 22 filter"
    )
    p.add_argument(
        "--filter-zeta",
        type=_positive,
        default=1.0 / math.sqrt(2.0),
        help="damping ratio of the Eq. 22 filter (0.7071: Butterworth; 1: the OCR's literal 2 w0 s)",
    )
    p.add_argument(
        "--window",
        type=_non_negative,
        nargs=2,
        metavar=("A", "B"),
        default=None,
        help="oscillation window [s] (7 10, or the last 30%% of a shorter run)",
    )
    p.add_argument(
        "--integrator",
        choices=["exact", "radau"],
        default="exact",
        help="plant integration: exact matrix exponential per step, or scipy Radau (slow)",
    )
    p.add_argument(
        "--analysis",
        action="store_true",
        help="also print the linear analysis (eigenvalues, sums of roots)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--plot-estimators",
        type=Path,
        default=None,
        metavar="OUT.png",
        help="run the fd1, fd2, desired and commanded estimators beside the loop (first law) "
        "and plot them against the true contact force at the first impact",
    )
    p.add_argument(
        "--plot", type=Path, default=None, metavar="OUT.png", help="write the Fig. 4 layout plot"
    )
    return p


def study_from_args(args: argparse.Namespace, law: Law) -> CaseStudy:
    """The :class:`CaseStudy` the parsed command line asks for, for ``law``."""
    plant = Plant(b2=args.b2, k2=args.k2, filtered=not args.no_filter, filter_zeta=args.filter_zeta)
    gains = Gains(m_des=args.m_des, k_p=args.kp, k_d=args.kd)
    window = None if args.window is None else (float(args.window[0]), float(args.window[1]))
    return CaseStudy(
        law=law,
        plant=plant,
        gains=gains,
        estimator=EstimatorMode.parse(args.estimator),
        duration=args.duration,
        window=window,
    )


def analysis_summary(study: CaseStudy) -> dict[str, Any]:
    """Linear analysis of ``study``'s loop: per (contact, filter) the roots and their sum against
    the hand derivation and the paper's formula (the latter is for the unfiltered loop)."""
    out: dict[str, Any] = {}
    paper = (
        paper_sum_of_roots_oic(study.plant)
        if study.law is Law.OIC
        else paper_sum_of_roots_mic(study.plant, study.gains)
    )
    for in_contact in (False, True):
        for filtered in (False, True):
            lin = linearize(study, in_contact, filtered)
            key = (
                f"{'contact' if in_contact else 'free'}_{'filtered' if filtered else 'unfiltered'}"
            )
            out[key] = {
                "eigenvalues": [[float(e.real), float(e.imag)] for e in lin.eigenvalues],
                "sum_of_roots": lin.sum_of_roots,
                "derived_sum": derived_sum_of_roots(study, filtered),
                "paper_formula": paper,
                "max_real_part": lin.max_real_part,
                "sampled_spectral_radius": lin.sampled_radius,
                "stable": lin.stable,
            }
    return out


def _text_summary(law_name: str, entry: dict[str, Any]) -> str:
    """The metrics of one law as a few human-readable lines."""

    def seconds(value: float | None) -> str:
        return "never" if value is None else f"{value:.3f} s"

    freq = entry["osc_freq_hz"]
    a, b = entry["window_s"]
    return (
        f"{law_name.upper()} (estimator {entry['estimator']}): first contact "
        f"{seconds(entry['t_contact_s'])}, last contact from {seconds(entry['t_contact_last_s'])} "
        f"({entry['contacts']} contacts)\n"
        f"  e_final {entry['e_final_m']:.4f} m, fc_min {entry['fc_min_n']:.1f} N, "
        f"fc_final {entry['fc_final_n']:.1f} N, F_applied_max {entry['f_applied_max_n']:.1f} N\n"
        f"  window {a:g}-{b:g} s: fc peak-to-peak {entry['fc_pp_n']:.2f} N, "
        f"oscillation {'none' if freq is None else f'{freq:.2f} Hz'}, "
        f"{entry['contacts_in_window']} contacts; diverged {entry['diverged']}; "
        f"wall time {entry['wall_time_s']:.2f} s"
    )


def _format_eig(e: complex) -> str:
    return f"{e.real:.3g}{e.imag:+.3g}j" if abs(e.imag) > 1e-9 else f"{e.real:.3g}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (argparse exits 2 on a bad argument)."""
    p = parser()
    args = p.parse_args(argv)
    if args.window is not None:
        a, b = args.window
        if not a < b <= args.duration:
            p.error(
                f"argument --window: need A < B <= duration ({args.duration:g}), got {a:g} {b:g}"
            )
    for option, target in (("--plot", args.plot), ("--plot-estimators", args.plot_estimators)):
        if target is not None and not target.parent.resolve().is_dir():
            p.error(f"argument {option}: no such directory {str(target.parent)!r}")
    runs: list[Run] = []
    report: dict[str, Any] = {}
    for i, law in enumerate(args.law):
        study = study_from_args(args, law)
        watch = OBSERVED_MODES if i == 0 and args.plot_estimators is not None else ()
        run = simulate(study, args.integrator, observers=watch)
        runs.append(run)
        entry = metrics(run).as_dict()
        if args.analysis:
            entry["linear"] = analysis_summary(study)
        report[law.value] = entry
    if args.plot is not None:
        plot_runs(runs, args.plot)
    if args.plot_estimators is not None:
        plot_estimates(runs[0], args.plot_estimators)
    if args.json:
        print(json.dumps(report[args.law[0].value] if len(args.law) == 1 else report, indent=2))
        return 0
    for law_name, entry in report.items():
        print(_text_summary(law_name, entry))
        for key, lin in entry.get("linear", {}).items():
            eig = ", ".join(_format_eig(complex(r, i)) for r, i in lin["eigenvalues"])
            print(
                f"  {key:20s} sum {lin['sum_of_roots']:.4f} (derived {lin['derived_sum']:.4f}, "
                f"paper {lin['paper_formula']:.4f}) stable {lin['stable']}: {eig}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
