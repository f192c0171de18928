"""Contact-force estimation (paper Eq. 18-21).

Eq. 18 solved for the contact wrench, with the measured end-effector wrenches:

    F_c_hat = M x_hat'' + F_w - F_o - G F_e,meas                                  (Eq. 21)

The object acceleration x_hat'' is what the modes differ in:

- ``fd1``: first backward difference of the measured twist, (x'_t - x'_{t-dt}) / dt
  (Eq. 20, first form);
- ``fd2``: second difference of the measured pose, (x_t - 2 x_{t-dt} + x_{t-2dt}) / dt^2
  (Eq. 20, second form; orientation through rotation vectors of successive rotations);
- ``fd3``: the second-order backward difference of the twist,
  (3 x'_t - 4 x'_{t-dt} + x'_{t-2dt}) / (2 dt), the "higher order" the paper mentions;
- ``desired``: the desired acceleration x_des'' (what OIC implementations used);
- ``commanded``: the last commanded acceleration of Eq. 19;
- ``exact``: no estimate: the true contact wrench is given (the paper's Sec. IV simulations);
- ``observer``: no acceleration at all: a momentum observer on the object (below).

Mode ``observer``. Eq. 18 is Eq. 4a, M x'' + F_w = F_c + F_o + G F_e, and with world-frame
twists its left side is the rate of the object's momentum p = M x' = (m v, I_world w), world
frame, the angular part about the centre of mass: d/dt (R I_body R^T w) = I_world w' +
w x (I_world w) = the angular rows of M x'' + F_w. So in the world frame

    dp/dt = F_c + F_o + G F_e

with the gyroscopic F_w inside dp/dt, not an input (in the body frame it would be one:
d/dt (I_body w_b) = tau_b - w_b x (I_body w_b), from the measured, noisy w). The observer
integrates the known wrenches and compares with the measured momentum:

    S_k = S_{k-1} + (G F_e,meas,k + F_o + r_{k-1}) (t_k - t_{k-1}),   S_0 = 0, r_0 = 0
    r_k = K_O (p_k - p_0 - S_k)                                       = F_c_hat

the forward-Euler form of r' = K_O (F_c - r): F_c seen through the first-order low-pass
K_O / (s + K_O), from the measured twist and rotation (p_k = M(R_k) x'_k) and the wrist
wrenches, differentiating nothing. For a contact wrench constant from t_0,
r_k = F_c (1 - (1 - K_O dt)^k): F_c (1 - exp(-K_O t)) to within K_O dt / 5 of F_c (for
K_O dt <= 0.1). The signs are Eq. 21's: with exact measurements r converges to the F_c of
``exact``.

K_O (``observer_gain`` [1/s]) is the observer's bandwidth [rad/s] (corner K_O / 2 pi Hz) and
1 / K_O its time constant. Noise enters r as about K_O m sigma_v from velocity noise sigma_v
(fd1's difference gives sqrt(2) m sigma_v / dt: K_O dt / sqrt(2) as much) and as
sigma_F sqrt(K_O dt / 2) from the net wrist-wrench noise sigma_F; a contact wrench rising at
a rate F_c' is seen F_c' / K_O late. K_O dt = 1 is fd1's difference, of the momentum. At the
nominal rate K_O dt must be at most 1 (beyond, forward Euler overshoots; beyond 2 it
diverges), so ``observer_gain`` is refused above ``sample_rate_hz``; a longer gap at run
time is taken as below.

The estimate is fed back (Eq. 10, 15b), and in the loop its lag can destabilise the contact:
K_O must be well above the frequency [rad/s] of the contact's oscillation. The default,
200 1/s (32 Hz, 5 ms), is twice the gain at which dual_arm_box oscillates (at 17-22 Hz,
~120 rad/s, the frequency fd2 with a 20 Hz filter oscillates at too): closed in one process
with issue 26's middle noise level (joints 1e-4 rad, 1e-3 rad/s; wrist 0.5 N, 0.05 N m;
object 1e-4 m, 1e-4 rad, 1e-3 m/s), K_O = 100 gives a 21 N peak-to-peak contact force in
the last 30 % of the run, 150 and above 0.6 N (fd1: 0.55 N); the estimate error over the
contact phase is 0.97 N RMS at 200 (fd1: 5.1 N; 300: 1.3 N, as velocity noise grows). For
the 2 kg box the noise terms above are 0.4 N and 0.2 N (fd1: ~3 N); at 1 kHz K_O dt = 0.2,
and the discrete step response is within 0.21 K_O dt of F_c of the continuous one (for
K_O dt <= 0.2). A low-pass filter after the observer adds its lag in the loop: dual_arm_box
oscillates with K_O = 200 and a 50 Hz filter.

A gap in the samples longer than 1 / K_O (K_O dt > 1, where the update above would overshoot
by K_O dt - 1) takes K_O dt = 1 instead: r_k = (p_k - p_{k-1}) / dt - G F_e,meas,k - F_o,
the mean contact wrench over the gap (with p_{k-1} = p_0 + S_{k-1} + r_{k-1} / K_O), and
S_k = p_k - p_0 - r_k / K_O, so that r_k = K_O (p_k - p_0 - S_k) still holds. The observer
restarts (p_0 is the next sample) on :meth:`ContactEstimator.reset` and when time does not
advance (a restart of the sensor stream).

Any mode but ``exact`` can be followed by a Butterworth low-pass filter (scipy) on the
estimate (the observer's own r_{k-1} stays the unfiltered one).
"""

from __future__ import annotations

from collections import deque
from enum import StrEnum
from typing import NamedTuple

import numpy as np

from mic_controller.core.object_dynamics import ObjectTerms, RigidObject
from mic_controller.core.spatial import rotation_vector
from mic_controller.core.validation import FloatArray, as_positive, parse_choice


class EstimatorMode(StrEnum):
    EXACT = "exact"
    FD1 = "fd1"
    FD2 = "fd2"
    FD3 = "fd3"
    DESIRED = "desired"
    COMMANDED = "commanded"
    OBSERVER = "observer"

    @classmethod
    def parse(cls, name: str) -> EstimatorMode:
        return parse_choice(cls, "estimator mode", name)


# The members, looked up once (an enum member's attribute lookup costs ~70 ns every tick).
_FD1, _FD2, _FD3 = EstimatorMode.FD1, EstimatorMode.FD2, EstimatorMode.FD3
_DESIRED, _COMMANDED, _EXACT = EstimatorMode.DESIRED, EstimatorMode.COMMANDED, EstimatorMode.EXACT
_OBSERVER = EstimatorMode.OBSERVER

# Mode observer's default gain K_O [1/s] (module docstring).
OBSERVER_GAIN = 200.0
# The observer's state array (ContactEstimator.observer_state), as the compiled tick reads it
# (tick_kernel.tick's ``observer``): K_O, then p_0, S and r_{k-1} (6 each) from OBSERVER_P0.
OBSERVER_P0 = 1
OBSERVER_SIZE = 19


class ObjectSample(NamedTuple):
    """One measurement of the object: time [s], position [m], rotation, twist (6, world).

    A named tuple: built every control tick, and a frozen dataclass costs a microsecond more."""

    t: float
    position: FloatArray
    rotation: FloatArray
    twist: FloatArray


class LowPass:
    """A streaming Butterworth low-pass over a vector signal (scipy's design, second-order sections)."""

    def __init__(self, cutoff_hz: float, sample_rate_hz: float, order: int) -> None:
        as_positive("filter cutoff_hz", cutoff_hz)
        as_positive("filter sample_rate_hz", sample_rate_hz)
        if cutoff_hz >= 0.5 * sample_rate_hz:
            raise ValueError(
                f"filter cutoff_hz must be below half the sample rate ({0.5 * sample_rate_hz} Hz), got {cutoff_hz}"
            )
        if order < 1:
            raise ValueError(f"filter order must be >= 1, got {order}")
        # Imported here, not at the top: scipy.signal (with the scipy.stats it pulls in) is over
        # a second of every controller's start-up, and only a filtered estimator needs it.
        from scipy import signal  # noqa: PLC0415

        self._sosfilt = signal.sosfilt
        self._sos = signal.butter(order, cutoff_hz, fs=sample_rate_hz, output="sos")
        self._zi_unit = signal.sosfilt_zi(self._sos)  # steady state for a unit step
        self._zi: FloatArray | None = None

    def __call__(self, x: FloatArray) -> FloatArray:
        if self._zi is None:  # start in steady state at the first sample: no start-up transient
            self._zi = self._zi_unit[:, :, None] * x[None, None, :]
        y, self._zi = self._sosfilt(self._sos, x[None, :], axis=0, zi=self._zi)
        return np.asarray(y[0], dtype=np.float64)


class ContactEstimator:
    """F_c_hat of Eq. 21 from the object's measured motion and the end-effector wrenches.

    Call :meth:`estimate` once per control tick, in time order. Until a mode has the samples
    it needs (the first tick or two), the acceleration estimate is zero; mode ``observer``
    estimates zero at its first sample (p_0) and has no acceleration estimate.

    ``observer_gain`` [1/s]: K_O of mode ``observer`` (module docstring), at most
    ``sample_rate_hz``; read in that mode only, as the filter settings are read only where
    there is a filter.
    """

    def __init__(
        self,
        obj: RigidObject,
        mode: EstimatorMode | str = EstimatorMode.FD1,
        filter_cutoff_hz: float | None = None,
        filter_order: int = 2,
        sample_rate_hz: float = 1000.0,
        observer_gain: float = OBSERVER_GAIN,
    ) -> None:
        self.object = obj
        self.mode = EstimatorMode.parse(mode.value if isinstance(mode, EstimatorMode) else mode)
        self._history: deque[ObjectSample] = deque(maxlen=3)
        self._filter = (
            None
            if filter_cutoff_hz is None or self.mode is EstimatorMode.EXACT
            else LowPass(filter_cutoff_hz, sample_rate_hz, filter_order)
        )
        self.last_acceleration = np.zeros(6)
        # Mode observer: K_O, p_0, S, r_{k-1} (OBSERVER_P0, OBSERVER_SIZE), changed only by
        # _observe and commit_observer, and set again at the first sample after a restart.
        self._observer = np.zeros(OBSERVER_SIZE)
        if self.mode is _OBSERVER:
            as_positive("estimator sample_rate_hz", sample_rate_hz)
            gain = as_positive("estimator observer_gain", observer_gain)
            if not gain <= sample_rate_hz:
                raise ValueError(
                    f"estimator observer_gain must be at most the sample rate ({sample_rate_hz} 1/s:"
                    f" K_O dt <= 1, else the discrete observer overshoots), got {observer_gain}"
                )
            self._observer[0] = gain

    @property
    def observer_gain(self) -> float:
        """K_O [1/s] of mode ``observer`` (0 in the other modes)."""
        return float(self._observer[0])

    def reset(self) -> None:
        """Forget the history (a restart of the sensor stream): the differences start again,
        and mode ``observer`` takes p_0 from the next sample."""
        self._history.clear()
        self.last_acceleration = np.zeros(6)
        self._observer[OBSERVER_P0:] = 0.0

    def acceleration_estimate(
        self,
        sample: ObjectSample,
        accel_desired: FloatArray,
        accel_commanded_last: FloatArray,
    ) -> FloatArray:
        """x_hat'' by the selected mode (the estimator's history is updated with ``sample``)."""
        history = self._push(sample)
        mode = self.mode
        if mode is _FD1 and len(history) >= 2:
            s0, s1 = history[-2], history[-1]
            return (s1.twist - s0.twist) / (s1.t - s0.t)  # Eq. 20, first form
        if mode is _DESIRED:
            return np.array(accel_desired, dtype=np.float64)
        if mode is _COMMANDED:
            return np.array(accel_commanded_last, dtype=np.float64)
        if mode is _FD3 and len(history) >= 3:
            s0, s1, s2 = history
            dt = 0.5 * (s2.t - s0.t)
            return (3.0 * s2.twist - 4.0 * s1.twist + s0.twist) / (2.0 * dt)
        if mode is _FD2 and len(history) >= 3:
            s0, s1, s2 = history  # Eq. 20, second form
            dt_a, dt_b = s1.t - s0.t, s2.t - s1.t
            accel = np.empty(6)
            accel[:3] = (
                (s2.position - s1.position) / dt_b - (s1.position - s0.position) / dt_a
            ) / (0.5 * (dt_a + dt_b))
            # Angular velocities from successive rotations (world frame), then their difference.
            w_a = rotation_vector(s1.rotation @ s0.rotation.T) / dt_a
            w_b = rotation_vector(s2.rotation @ s1.rotation.T) / dt_b
            accel[3:] = (w_b - w_a) / (0.5 * (dt_a + dt_b))
            return accel
        return np.zeros(6)

    def _push(self, sample: ObjectSample) -> deque[ObjectSample]:
        """The history, with ``sample`` appended."""
        history = self._history
        if history and sample.t <= history[-1].t:
            history.clear()  # time went backwards (restart): the differences are meaningless
        history.append(sample)
        return history

    def begin_difference(self, sample: ObjectSample) -> ObjectSample | None:
        """:meth:`begin` in mode fd1 for a caller that takes Eq. 20's difference itself (the
        compiled tick): the history updated with ``sample``, and the sample before it (None if
        there is none: the estimate is zero). The caller sets :attr:`last_acceleration`."""
        history = self._push(sample)
        return history[-2] if len(history) >= 2 else None

    def begin_observer(self, sample: ObjectSample) -> float | None:
        """The part of :meth:`estimate` before the observer's update in mode ``observer``, for
        a caller that updates it itself (the compiled tick): the history updated with
        ``sample``, and the time [s] since the sample before it, None if there is none (the
        observer starts at ``sample``: p_0 = p, S = 0, r = 0). The observer state
        (:attr:`observer_state`) is left as it was: the caller commits the new one
        (:meth:`commit_observer`)."""
        history = self._push(sample)
        return sample.t - history[-2].t if len(history) >= 2 else None

    @property
    def observer_state(self) -> FloatArray:
        """Mode ``observer``'s state, the array itself: K_O, then p_0, S and r_{k-1} [N s,
        N m s; N s, N m s; N, N m] from OBSERVER_P0 (6 each); read by the compiled tick."""
        return self._observer

    def commit_observer(self, state: FloatArray) -> None:
        """The observer state after a tick another caller computed: p_0, S, r (18 values)."""
        self._observer[OBSERVER_P0:] = state

    def _observe(
        self,
        dt: float | None,
        momentum: FloatArray,
        ee_wrench_net: FloatArray,
        gravity_wrench: FloatArray,
    ) -> FloatArray:
        """r_k (module docstring), the state updated; ``dt`` None: the observer starts."""
        state = self._observer
        p0, integral, r = state[1:7], state[7:13], state[13:19]
        if dt is None:
            p0[:] = momentum
            integral[:] = 0.0
            r[:] = 0.0
            return np.zeros(6)
        gain = state[0]
        if gain * dt <= 1.0:
            integral += (ee_wrench_net + gravity_wrench + r) * dt
            r[:] = gain * (momentum - p0 - integral)
        else:  # a gap: the mean contact wrench over it, p_{k-1} = p_0 + S_{k-1} + r_{k-1} / K_O
            r[:] = (momentum - p0 - integral - r / gain) / dt - (ee_wrench_net + gravity_wrench)
            integral[:] = momentum - p0 - r / gain
        return r.copy()

    @property
    def filtered(self) -> bool:
        """A low-pass filter follows the estimate."""
        return self._filter is not None

    def begin(
        self,
        sample: ObjectSample,
        accel_desired: FloatArray,
        accel_commanded_last: FloatArray,
    ) -> FloatArray | None:
        """The part of :meth:`estimate` before Eq. 21, for a caller that evaluates Eq. 21
        itself (the compiled tick, which needs an estimator without a filter): the history
        updated with ``sample``, and x_hat'' (None in mode ``exact``: the caller uses the
        exact contact wrench). Not for mode ``observer``, which has no x_hat'' (see
        :meth:`begin_observer`)."""
        if self.mode is _OBSERVER:
            raise ValueError("estimator mode 'observer' has no acceleration: use begin_observer")
        if self.mode is _EXACT:
            self._history.append(sample)
            return None
        accel = self.acceleration_estimate(sample, accel_desired, accel_commanded_last)
        self.last_acceleration = accel
        return accel

    def state(self) -> tuple[tuple[ObjectSample, ...], FloatArray]:
        """What :meth:`estimate` changes (the history, the last acceleration), for :meth:`restore`."""
        return tuple(self._history), self.last_acceleration

    def restore(self, state: tuple[tuple[ObjectSample, ...], FloatArray]) -> None:
        """Back to a :meth:`state` (a tick that was computed again another way)."""
        history, self.last_acceleration = state
        self._history.clear()
        self._history.extend(history)

    def estimate(
        self,
        sample: ObjectSample,
        ee_wrench_net: FloatArray,
        accel_desired: FloatArray,
        accel_commanded_last: FloatArray,
        contact_wrench_exact: FloatArray | None = None,
        object_terms: ObjectTerms | None = None,
    ) -> FloatArray:
        """F_c_hat [N, N m] at the centre of mass, world frame (Eq. 21).

        ``ee_wrench_net`` is G F_e,meas: the net wrench the end-effectors apply at the centre
        of mass, from the wrist force sensors. In ``exact`` mode ``contact_wrench_exact`` is
        returned as it is (it must be given). ``object_terms``: M, F_w and F_o of this
        estimator's object at ``sample`` when the caller has them already (the control law
        does); computed here otherwise. In mode ``observer`` the estimate is the observer's
        r_k (module docstring), from the momentum M x' at ``sample``.
        """
        if self.mode is _EXACT and contact_wrench_exact is None:
            raise ValueError("estimator mode 'exact' needs contact_wrench_exact, got None")
        dt: float | None = None
        accel: FloatArray | None = None
        if self.mode is _OBSERVER:
            dt = self.begin_observer(sample)
        else:
            accel = self.begin(sample, accel_desired, accel_commanded_last)
            if accel is None:  # mode exact
                return np.array(contact_wrench_exact, dtype=np.float64)
        terms = (
            self.object.terms(sample.rotation, sample.twist[3:])
            if object_terms is None
            else object_terms
        )
        if accel is None:  # mode observer
            wrench = self._observe(
                dt,
                terms.mass_matrix.dot(sample.twist),  # p = (m v, I_world w)
                ee_wrench_net,
                terms.gravity_wrench,
            )
        else:
            wrench = (
                terms.mass_matrix.dot(accel)
                + terms.nonlinear_wrench
                - terms.gravity_wrench
                - ee_wrench_net  # Eq. 21
            )
        if self._filter is not None:
            wrench = self._filter(wrench)
        return np.asarray(wrench, dtype=np.float64)
