"""The study's cases, their runs in one process and the figures of each (see the package)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from mic_controller.analysis import metrics
from mic_controller.scenario import load_views
from mic_sim_bridge import inprocess

SCENARIO = "dual_arm_box"
LAW = "mic"
# Issue 26's middle noise level: the standard deviation of each sensor's Gaussian noise
# (config/scenarios/README.md, `sensors:`), in SI units.
MIDDLE_NOISE: dict[str, float] = {
    "joint_position_noise": 1e-4,  # [rad]
    "joint_velocity_noise": 1e-3,  # [rad/s]
    "wrench_force_noise": 0.5,  # [N]
    "wrench_torque_noise": 0.05,  # [N m]
    "object_position_noise": 1e-4,  # [m]
    "object_orientation_noise": 1e-4,  # [rad]
    "object_velocity_noise": 1e-3,  # [m/s] (and rad/s, the twist's angular part)
}
NOISE_UNITS = {
    "joint_position_noise": "rad",
    "joint_velocity_noise": "rad/s",
    "wrench_force_noise": "N",
    "wrench_torque_noise": "N m",
    "object_position_noise": "m",
    "object_orientation_noise": "rad",
    "object_velocity_noise": "m/s",
}
NOISE_LEVELS: dict[str, float] = {"half": 0.5, "middle": 1.0, "double": 2.0}  # x MIDDLE_NOISE
MASS_ERRORS = (0.0, 0.3)  # the world's object mass is (1 + error) x the controller's
ESTIMATORS = ("exact", "fd1", "fd2", "fd3", "observer", "desired", "commanded")
FILTERS_HZ: tuple[float | None, ...] = (None, 20.0, 50.0)  # None: no filter
RATE_HZ = 1000.0  # the scenario's control (and sensor) rate
PHYSICS_STEP_S = 0.0005  # dual_arm_box's physics step, kept at every rate of the sweep
OBSERVER_GAIN = 200.0  # the default K_O [1/s]
IMPACT_S = 0.05  # the impact: the first 50 ms from the first contact
TAIL_FRACTION = 0.3  # the verdict's window: the last 30 % of the run (mic_analyze's window)
PP_BOUND_N = 2.0  # bounded: no saturated tick and |f_c| peak-to-peak <= 2 N in the window
TARGET_OBSERVER_RMS_N = 2.0  # issue 26's target for the observer at the middle level
# The sweeps beside the grid, at the middle noise level, both mass errors: what the policy's
# bands need (a filter cutoff above 50 Hz, the observer's gain, other control rates).
SWEEP_FILTERS_HZ = (100.0,)
SWEEP_OBSERVER_GAINS = (100.0, 150.0, 400.0, 1000.0)
SWEEP_RATES_HZ = (500.0, 2000.0)
# The runs whose traces the plot shows (middle noise, no mass error, 1 kHz, default K_O).
TRACED: tuple[tuple[str, float | None], ...] = (
    ("exact", None),
    ("fd1", None),
    ("fd2", None),
    ("fd3", None),
    ("observer", None),
    ("fd1", 20.0),
)


@dataclass(frozen=True)
class Case:
    """One closed-loop run of the study."""

    estimator: str
    filter_hz: float | None = None
    noise: str = "middle"
    mass_error: float = 0.0
    rate_hz: float = RATE_HZ
    observer_gain: float = OBSERVER_GAIN
    part: str = "grid"  # grid | sweep

    @property
    def label(self) -> str:
        """``fd1``, ``fd1 @ 20 Hz``, ``observer K_O 100``, ``fd1 (500 Hz)``."""
        text = self.estimator
        if self.filter_hz is not None:
            text += f" @ {self.filter_hz:g} Hz"
        if self.estimator == "observer" and self.observer_gain != OBSERVER_GAIN:
            text += f", K_O {self.observer_gain:g}"
        if self.rate_hz != RATE_HZ:
            text += f" ({self.rate_hz:g} Hz)"
        return text

    def overrides(self) -> list[str]:
        """The scenario's ``--set`` keys of this case."""
        scale = NOISE_LEVELS[self.noise]
        sets = [f"world.sensors.{k}={v * scale!r}" for k, v in MIDDLE_NOISE.items()]
        sets.append(f"controller.estimator={self.estimator}")
        if self.filter_hz is not None:  # dual_arm_box.yaml has none
            sets.append(f"controller.estimator_filter_hz={self.filter_hz!r}")
        sets.append(f"controller.observer_gain={self.observer_gain!r}")
        if self.rate_hz != RATE_HZ:
            substeps = max(1, round(1.0 / (self.rate_hz * PHYSICS_STEP_S)))
            sets += [f"physics.control_rate_hz={self.rate_hz!r}", f"physics.substeps={substeps}"]
        return sets


@dataclass
class Outcome:
    """A case's figures (module docstring of the page: the definitions)."""

    case: Case
    t_contact_s: float | None = None
    error_rms_n: float | None = None  # |F_c_hat - F_c| (force), RMS over the contact phase
    impact_rms_n: float | None = None  # the same over the impact (IMPACT_S from first contact)
    impact_max_n: float | None = None
    pp_n: float | None = None  # |f_c| peak-to-peak in the last 30 % of the run
    osc_hz: float | None = None  # its dominant frequency (None below 1 N peak-to-peak)
    contacts_in_tail: int = 0  # contacts that begin in the last 30 %
    saturated: int = 0  # ticks with a saturated effort
    ticks: int = 0
    wall_s: float = 0.0
    failed: str | None = None  # the run stopped: why
    trace: dict[str, list[float]] = field(default_factory=dict, repr=False)

    @property
    def bounded(self) -> bool:
        return (
            self.failed is None
            and self.saturated == 0
            and self.pp_n is not None
            and self.pp_n <= PP_BOUND_N
        )

    def record(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("trace")
        out["label"] = self.case.label
        out["bounded"] = self.bounded
        out["wall_s"] = round(self.wall_s, 2)
        return out


def grid_cases() -> list[Case]:
    """The grid: estimator x filter x noise level x mass error (``exact`` has no filter)."""
    return [
        Case(est, f, noise, mass)
        for est in ESTIMATORS
        for f in FILTERS_HZ
        if not (est == "exact" and f is not None)
        for mass in MASS_ERRORS
        for noise in NOISE_LEVELS
    ]


def sweep_cases() -> list[Case]:
    """The sweeps at the middle noise level (both mass errors)."""
    cases = [
        Case(est, f, mass_error=mass, part="sweep")
        for est in ESTIMATORS
        if est != "exact"
        for f in SWEEP_FILTERS_HZ
        for mass in MASS_ERRORS
    ]
    cases += [
        Case("observer", None, mass_error=mass, observer_gain=gain, part="sweep")
        for gain in SWEEP_OBSERVER_GAINS
        for mass in MASS_ERRORS
    ]
    cases += [
        Case(est, None, mass_error=mass, rate_hz=rate, part="sweep")
        for rate in SWEEP_RATES_HZ
        for est in ESTIMATORS
        for mass in MASS_ERRORS
    ]
    return cases


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def evaluate(case: Case, keep_trace: bool = False) -> Outcome:
    """Run ``case`` and measure it."""
    out = Outcome(case)
    overrides = case.overrides()
    views = load_views(SCENARIO, overrides)
    mass = views.controller.object.mass * (1.0 + case.mass_error)
    if case.mass_error:
        views = load_views(SCENARIO, [*overrides, f"world.object.mass={mass!r}"])
    start = time.perf_counter()
    try:
        run = inprocess.run(views.controller, LAW, None, case.estimator, views.world)
    except Exception as exc:  # a diverging loop (non-finite effort, a plant error): a verdict
        out.failed = f"{type(exc).__name__}: {exc}"
        out.wall_s = time.perf_counter() - start
        return out
    out.wall_s = time.perf_counter() - start
    a = run.arrays()
    t = a["t"]
    dt = views.controller.physics.control_period_s
    out.ticks = len(t)
    force = np.linalg.norm(a["contact"][:, :3], axis=1)
    error = np.linalg.norm(a["contact_estimate"][:, :3] - a["contact"][:, :3], axis=1)
    out.saturated = int(np.count_nonzero(a["saturated"]))
    window = metrics.default_window(len(t) * dt)
    tail = metrics.window_mask(t, window)
    out.pp_n = _num(metrics.peak_to_peak(force[tail]))
    out.osc_hz = metrics.oscillation_frequency(t[tail], force[tail])
    out.contacts_in_tail = int(
        np.count_nonzero(metrics.window_mask(metrics.contact_onsets(t, force), window))
    )
    out.t_contact_s = metrics.first_time_above(t, force)
    if out.t_contact_s is not None:
        phase = t >= out.t_contact_s - 1e-9
        impact = phase & (t < out.t_contact_s + IMPACT_S - 1e-9)
        out.error_rms_n = _num(metrics.rms(error[phase]))
        out.impact_rms_n = _num(metrics.rms(error[impact]))
        out.impact_max_n = _num(float(np.max(error[impact])))
    if keep_trace:
        out.trace = {
            "t": t.tolist(),
            "force": force.tolist(),
            "estimate": np.linalg.norm(a["contact_estimate"][:, :3], axis=1).tolist(),
        }
    return out


def traced(case: Case) -> bool:
    return (
        case.part == "grid"
        and case.noise == "middle"
        and case.mass_error == 0.0
        and (case.estimator, case.filter_hz) in TRACED
    )


def run_all(
    cases: Sequence[Case], progress: Callable[[int, Outcome], None] | None = None
) -> list[Outcome]:
    outcomes = []
    for k, case in enumerate(cases):
        outcome = evaluate(case, keep_trace=traced(case))
        outcomes.append(outcome)
        if progress is not None:
            progress(k, outcome)
    return outcomes


def _pct(x: float) -> str:
    return "0" if x == 0 else f"+{100 * x:g} %"


def _f(x: float | None, digits: int = 2) -> str:
    if x is None:
        return "-"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.{digits}f}"
