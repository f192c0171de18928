"""The contact-force estimators under sensor noise, closed in one process on dual_arm_box with
MIC: per estimator (exact, fd1, fd2, fd3, observer, desired, commanded), with and without a
low-pass filter, x noise level x object mass error; writes the study's page, plot and data.

    python -m mic_sim_bridge.estimator_study --out docs/

writes ``estimator_study.md``, ``img/estimator_study.png`` and ``estimator_study.json`` into
``--out``. Every run is :func:`mic_sim_bridge.inprocess.run` (the plant and the controller code
of sim_node + mic_node in one process, no DDS, the world scenario's sensor noise on every
measurement, seeded: a run is repeatable bit for bit), one after the other on one core.

A module, not a script under docs/: it is installed with the package (``python -m`` from any
folder, like ``mic_controller.case_study``), its definitions (the noise levels, the metrics,
the verdict) are importable by the tests that hold :mod:`mic_controller.rules.estimator_policy`
to the study, and ruff and mypy see it.
"""

from __future__ import annotations

import json
import math
import pickle
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mic_controller import exit_codes
from mic_controller.analysis import metrics
from mic_controller.rules import estimator_policy
from mic_controller.scenario import ScenarioError, load_views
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


# ----------------------------------------------------------------------------- verdicts
def middle_verdicts(outcomes: Iterable[Outcome]) -> dict[estimator_policy.Config, bool]:
    """Per configuration run at the middle noise level: bounded at both mass errors."""
    verdicts: dict[estimator_policy.Config, bool] = {}
    for o in outcomes:
        c = o.case
        if c.noise != "middle":
            continue
        key = estimator_policy.Config(c.estimator, c.filter_hz, c.rate_hz, c.observer_gain)
        verdicts[key] = verdicts.get(key, True) and o.bounded
    return verdicts


def policy_disagreements(verdicts: dict[estimator_policy.Config, bool]) -> list[str]:
    """The configurations where the code's table says otherwise than the study."""
    lines = []
    for config, bounded in verdicts.items():
        decision = estimator_policy.decide(config)
        if decision.allowed != bounded:
            lines.append(
                f"{estimator_policy.describe(config)}: the study finds it "
                f"{'bounded' if bounded else 'unbounded'}, the table "
                f"{'allows' if decision.allowed else 'refuses'} it"
            )
    return lines


CUTOFF_POINTS = tuple(sorted({f for f in FILTERS_HZ if f is not None} | set(SWEEP_FILTERS_HZ)))
GAIN_POINTS = tuple(sorted({OBSERVER_GAIN, *SWEEP_OBSERVER_GAINS}))
RATE_POINTS = tuple(sorted({RATE_HZ, *SWEEP_RATES_HZ}))
INF = math.inf
Band = tuple[float, float]


def summary(outcomes: Sequence[Outcome], config: estimator_policy.Config, show: str = "") -> str:
    """A studied point's figures for the policy's reasons: the worse of the two mass errors.
    ``show``: the dimension the reason lists points along (filter, rate or gain), named at
    every point, the default included."""
    runs = [
        o
        for o in outcomes
        if o.case.noise == "middle"
        and estimator_policy.Config(
            o.case.estimator, o.case.filter_hz, o.case.rate_hz, o.case.observer_gain
        )
        == config
    ]
    worst = max(runs, key=lambda o: (not o.bounded, o.saturated, o.pp_n or INF))
    where = []
    if config.filter_hz is not None:
        where.append(f"{config.filter_hz:g} Hz filter")
    elif show == "filter":
        where.append("no filter")
    if config.estimator == "observer" and (config.observer_gain != OBSERVER_GAIN or show == "gain"):
        where.append(f"K_O {config.observer_gain:g}")
    if config.rate_hz != RATE_HZ or show == "rate":
        where.append(f"{config.rate_hz:g} Hz")
    head = ", ".join(where) + ": " if where else ""
    if worst.failed:
        return f"{head}stopped ({worst.failed.splitlines()[0][:50]})"
    text = f"{head}{_f(worst.pp_n)} N p-p"
    if worst.osc_hz is not None and not worst.bounded:
        text += f" at {worst.osc_hz:.0f} Hz"
    if worst.saturated:
        text += f", {worst.saturated} of {worst.ticks} ticks saturated"
    if worst.case.mass_error and not worst.bounded:
        text += " (+30 % mass)"
    return text


def _runs(points: Sequence[float], ok: Sequence[bool]) -> list[Band]:
    """The maximal runs of consecutive bounded points, as bands."""
    bands: list[Band] = []
    start: float | None = None
    for k, (x, good) in enumerate(zip(points, ok, strict=True)):
        if good and start is None:
            start = x
        if start is not None and (not good or k == len(points) - 1):
            bands.append((start, x if good else points[k - 1]))
            start = None
    return bands


def _gaps(allowed: Sequence[Band]) -> list[Band]:
    """The parts of (0, inf) outside ``allowed`` (bands that meet an allowed band at its end:
    the rows' order gives the end to the allowed one)."""
    gaps, low = [], 0.0
    for a, b in sorted(allowed):
        if a > low:
            gaps.append((low, a))
        low = b
    if low < INF:
        gaps.append((low, INF))
    return gaps


def _refused_in(
    gap: Band, points: Sequence[float], ok: Sequence[bool], cite: Callable[[float], str]
) -> str | None:
    bad = [
        cite(x) for x, good in zip(points, ok, strict=True) if not good and gap[0] <= x <= gap[1]
    ]
    return "; ".join(bad) if bad else None


def _rate_band(low: float, high: float) -> Band:
    return (round(0.99 * low, 6), round(1.01 * high, 6))


def policy_rows(outcomes: Sequence[Outcome]) -> list[estimator_policy.Row]:
    """The table the study implies (module docstring of :mod:`.estimator_policy`): allowed
    bands between studied points bounded at both ends, refused bands citing the figures."""
    verdicts = middle_verdicts(outcomes)
    rows = [r for r in estimator_policy.TABLE if r.estimator == "exact"]
    for est in ESTIMATORS:
        if est != "exact":
            rows += _estimator_rows(est, outcomes, verdicts)
    return rows


def _estimator_rows(
    est: str, outcomes: Sequence[Outcome], verdicts: dict[estimator_policy.Config, bool]
) -> list[estimator_policy.Row]:
    row, config = estimator_policy.Row, estimator_policy.Config
    anything: Band = (0.0, INF)
    at_1k = _rate_band(RATE_HZ, RATE_HZ)
    default_gain: Band = (OBSERVER_GAIN, OBSERVER_GAIN) if est == "observer" else anything
    allowed: list[estimator_policy.Row] = []
    refused: list[estimator_policy.Row] = []

    def cite(c: estimator_policy.Config, show: str = "") -> str:
        return summary(outcomes, c, show)

    # Without a filter, across the studied rates (the observer at its default gain; at 1 kHz
    # its gain band below too).
    unfiltered = [config(est, None, r, OBSERVER_GAIN) for r in RATE_POINTS]
    ok = [verdicts.get(c, False) for c in unfiltered]
    for a, b in _runs(RATE_POINTS, ok):
        figures = "; ".join(cite(c, "rate") for c in unfiltered if a <= c.rate_hz <= b)
        allowed.append(row(est, None, _rate_band(a, b), default_gain, True, f"bounded: {figures}"))
    refused += [
        row(est, None, _rate_band(c.rate_hz, c.rate_hz), anything, False, cite(c))
        for c, good in zip(unfiltered, ok, strict=True)
        if not good and not (est == "observer" and c.rate_hz == RATE_HZ)
    ]
    if est == "observer":  # at 1 kHz, across the studied gains
        gains = [config(est, None, RATE_HZ, g) for g in GAIN_POINTS]
        ok = [verdicts.get(c, False) for c in gains]
        bands = _runs(GAIN_POINTS, ok)
        for a, b in bands:
            figures = "; ".join(cite(c, "gain") for c in gains if a <= c.observer_gain <= b)
            allowed.append(row(est, None, at_1k, (a, b), True, f"bounded: {figures}"))
        for gap in _gaps(bands):
            why = _refused_in(gap, GAIN_POINTS, ok, lambda g: cite(config(est, None, RATE_HZ, g)))
            if why:
                refused.append(row(est, None, at_1k, gap, False, why))
    # With a filter, at 1 kHz (the observer at its default gain); no filter counts as an
    # infinite cutoff, the end of the cutoffs' range.
    points = (*CUTOFF_POINTS, INF)
    filtered = [config(est, None if f == INF else f, RATE_HZ, OBSERVER_GAIN) for f in points]
    ok = [verdicts.get(c, False) for c in filtered]
    bands = [(a, b) for a, b in _runs(points, ok) if a < INF]
    for a, b in bands:
        figures = "; ".join(
            cite(c) for c in filtered if c.filter_hz is not None and a <= c.filter_hz <= b
        )
        allowed.append(row(est, (a, b), at_1k, default_gain, True, f"bounded: {figures}"))
    for gap in _gaps(bands):
        why = _refused_in(  # no filter, the limit of a high cutoff, cited as well
            gap,
            points,
            ok,
            lambda f: cite(config(est, None if f == INF else f, RATE_HZ, OBSERVER_GAIN), "filter"),
        )
        if why:
            refused.append(row(est, gap, at_1k, anything, False, why))
    return allowed + refused


def policy_source(rows: Sequence[estimator_policy.Row]) -> str:
    """``rows`` as the Python of :data:`estimator_policy.TABLE` (to paste there)."""

    def band(b: Band | None) -> str:
        if b is None:
            return "None"
        if b == (0.0, INF):
            return "ANY"
        return "(" + ", ".join("INF" if x == INF else repr(float(x)) for x in b) + ")"

    lines = ["# fmt: off", "TABLE: tuple[Row, ...] = ("]
    lines += [
        f"    Row({json.dumps(r.estimator)}, {band(r.filter_hz)}, {band(r.rate_hz)}, "
        f"{band(r.observer_gain)}, {r.allowed}, {json.dumps(r.reason)}),"
        for r in rows
    ]
    lines += [")", "# fmt: on"]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- the page
def _f(x: float | None, digits: int = 2) -> str:
    if x is None:
        return "-"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.{digits}f}"


def _pct(x: float) -> str:
    return "0" if x == 0 else f"+{100 * x:g} %"


def find(
    outcomes: Sequence[Outcome],
    estimator: str,
    filter_hz: float | None = None,
    noise: str = "middle",
    mass_error: float = 0.0,
    **kw: Any,
) -> Outcome:
    for o in outcomes:
        c = o.case
        if (c.estimator, c.filter_hz, c.noise, c.mass_error) == (
            estimator,
            filter_hz,
            noise,
            mass_error,
        ) and all(getattr(c, k) == v for k, v in kw.items()):
            return o
    raise KeyError((estimator, filter_hz, noise, mass_error, kw))


def table(outcomes: Sequence[Outcome]) -> list[str]:
    head = (
        "| estimator | filter | rate, K_O | noise | mass error | t contact [s] | "
        "error RMS, contact [N] | error RMS, impact [N] | error max, impact [N] | "
        "f_c p-p, last 30 % [N] | osc. [Hz] | contacts, last 30 % | saturated ticks | verdict |"
    )
    lines = [head, "|" + "---|" * 14]
    for o in outcomes:
        c = o.case
        gain = f", K_O {c.observer_gain:g}" if c.estimator == "observer" else ""
        verdict = "**bounded**" if o.bounded else "unbounded"
        if o.failed:
            verdict += f" (stopped: {o.failed.splitlines()[0][:60]})"
        lines.append(
            f"| {c.estimator} | {'-' if c.filter_hz is None else f'{c.filter_hz:g} Hz'} | "
            f"{c.rate_hz:g} Hz{gain} | {c.noise} | {_pct(c.mass_error)} | "
            f"{_f(o.t_contact_s, 3)} | {_f(o.error_rms_n)} | {_f(o.impact_rms_n)} | "
            f"{_f(o.impact_max_n)} | {_f(o.pp_n)} | {_f(o.osc_hz, 1)} | {o.contacts_in_tail} | "
            f"{o.saturated} | {verdict} |"
        )
    return lines


def policy_table() -> list[str]:
    def gain(row: estimator_policy.Row) -> str:
        if row.estimator != "observer":
            return "-"
        return estimator_policy.band_text(row.observer_gain, "1/s", strict=not row.allowed)

    return [
        "| estimator | filter cutoff | control rate | observer gain K_O | allowed | why |",
        "|---|---|---|---|---|---|",
    ] + [
        f"| {row.estimator} | "
        f"{estimator_policy.band_text(row.filter_hz, 'Hz', 'none', strict=not row.allowed)} | "
        f"{estimator_policy.rate_text(row.rate_hz)} | {gain(row)} | "
        f"{'yes' if row.allowed else '**no**'} | {row.reason} |"
        for row in estimator_policy.TABLE
    ]


def conclusions(outcomes: Sequence[Outcome]) -> list[str]:
    """The page's conclusions, from the figures."""

    def at(est: str, f: float | None = None, noise: str = "middle", **kw: Any) -> Outcome:
        return find(outcomes, est, f, noise, **kw)

    obs, fd1, fd2, fd3 = at("observer"), at("fd1"), at("fd2"), at("fd3")
    verdicts = middle_verdicts(outcomes)
    nominal = {
        k: ok
        for k, ok in verdicts.items()
        if k.rate_hz == RATE_HZ and k.observer_gain == OBSERVER_GAIN
    }

    def listed(ok: bool) -> str:
        parts = []
        for est in ESTIMATORS:
            cutoffs = sorted(
                (INF if k.filter_hz is None else k.filter_hz)
                for k, good in nominal.items()
                if k.estimator == est and good == ok
            )
            if cutoffs:
                text = ", ".join("no filter" if f == INF else f"{f:g} Hz" for f in cutoffs)
                parts.append(f"{est} ({text})")
        return "; ".join(parts)

    met = (obs.error_rms_n or INF) <= TARGET_OBSERVER_RMS_N
    levels = list(NOISE_LEVELS)
    twenty = {e: at(e, 20.0) for e in ESTIMATORS if e != "exact"}
    ringing = [e for e in ("fd1", "fd2", "fd3") if not twenty[e].bounded]
    split = sorted(
        estimator_policy.describe(
            estimator_policy.Config(
                o.case.estimator, o.case.filter_hz, o.case.rate_hz, o.case.observer_gain
            )
        )
        + f" (bounded only {'with' if o.bounded else 'without'} the mass error)"
        for o in outcomes
        if o.case.noise == "middle"
        and o.case.mass_error == 0.0
        and o.bounded
        != find(
            outcomes,
            o.case.estimator,
            o.case.filter_hz,
            "middle",
            0.3,
            rate_hz=o.case.rate_hz,
            observer_gain=o.case.observer_gain,
        ).bounded
    )
    gains = {g: at("observer", observer_gain=g) for g in GAIN_POINTS}
    rates = {r: {e: at(e, rate_hz=r) for e in ("fd1", "observer")} for r in RATE_POINTS}
    heavy = {e: at(e, mass_error=0.3) for e in ("fd1", "observer")}
    bias = 0.3 * 2.0 * 9.81
    disagreements = policy_disagreements(verdicts)
    return [
        f"- **The observer {'meets' if met else 'misses'} the target**: at the middle noise "
        "level its estimate "
        f"error is {_f(obs.error_rms_n)} N RMS over the contact phase against the target's "
        f"{TARGET_OBSERVER_RMS_N:g} N (fd1: {_f(fd1.error_rms_n)} N, fd3: "
        f"{_f(fd3.error_rms_n)} N), with {_f(obs.pp_n)} N peak-to-peak in the last 30 % and no "
        f"saturated tick. At the impact it is {_f(obs.impact_rms_n)} N RMS "
        f"({_f(obs.impact_max_n)} N at most) against fd1's {_f(fd1.impact_rms_n)} N: the "
        f"observer lags the rising force by 1 / K_O = {1e3 / OBSERVER_GAIN:g} ms where fd1 is "
        f"noisy (at half the noise fd1 does better there, {_f(at('fd1', noise='half').impact_rms_n)} "
        f"N against {_f(at('observer', noise='half').impact_rms_n)} N). fd1's error is in "
        f"proportion to the noise ({', '.join(_f(at('fd1', noise=n).error_rms_n) for n in levels)} "
        "N at half, middle and double), the observer's less so "
        f"({', '.join(_f(at('observer', noise=n).error_rms_n) for n in levels)} N: part of it "
        "is the lag, which the noise does not change).",
        f"- **fd2 is unbounded without a filter**: {fd2.saturated} of {fd2.ticks} ticks "
        f"saturated at the middle level, estimate error {_f(fd2.error_rms_n)} N RMS. The second "
        "difference of a position with 1e-4 m of noise at 1 kHz has sqrt(6) x 1e-4 / 1e-6 = "
        "245 m/s^2 of noise, 490 N per axis on the 2 kg box, 850 N over the three: what is "
        f"measured. At 500 Hz it is a quarter ({_f(at('fd2', rate_hz=500.0).error_rms_n)} N) and "
        f"still saturates ({at('fd2', rate_hz=500.0).saturated} ticks); at 2 kHz "
        f"{at('fd2', rate_hz=2000.0).saturated} of {at('fd2', rate_hz=2000.0).ticks} ticks "
        "saturate.",
        "- **A low-pass filter on the estimate puts its lag into the contact loop.** With a "
        f"20 Hz filter no estimator is bounded: {', '.join(ringing)} ring at "
        f"{twenty['fd1'].osc_hz or 0:.0f} Hz with {_f(twenty['fd1'].pp_n)} N peak-to-peak "
        f"({twenty['fd1'].contacts_in_tail} separate contacts in the last 30 %, as issue 26 "
        f"saw with fd2), the observer at {twenty['observer'].osc_hz or 0:.0f} Hz with "
        f"{_f(twenty['observer'].pp_n)} N; desired and commanded saturate "
        f"({twenty['desired'].saturated} and {twenty['commanded'].saturated} ticks). At 50 Hz, "
        "2.5x above the contact's 17-22 Hz mode, fd1 and fd3 are bounded and have the "
        f"smallest errors of all ({_f(at('fd1', 50.0).error_rms_n)} and "
        f"{_f(at('fd3', 50.0).error_rms_n)} N RMS; at the impact "
        f"{_f(at('fd1', 50.0).impact_rms_n)} and {_f(at('fd3', 50.0).impact_rms_n)} N, the "
        "filter's lag); the observer is not: its own lag (a first-order 32 Hz) and the "
        f"filter's make it ring at {at('observer', 50.0).osc_hz or 0:.0f} Hz "
        f"({_f(at('observer', 50.0).pp_n)} N); at 100 Hz it is bounded again "
        f"({_f(at('observer', 100.0).pp_n)} N). fd2 filtered at 50 or 100 Hz passes the "
        f"bound ({_f(at('fd2', 50.0).pp_n)} and {_f(at('fd2', 100.0).pp_n)} N) with an "
        f"estimate that is no use ({_f(at('fd2', 50.0).error_rms_n)} and "
        f"{_f(at('fd2', 100.0).error_rms_n)} N RMS), and by a margin of two: at double the "
        f"noise it is {_f(at('fd2', 50.0, 'double').pp_n)} N. commanded saturates with any "
        "filter (its estimate feeds the next commanded acceleration, through the filter).",
        "- **The observer's gain**: K_O = "
        + ", ".join(
            f"{g:g}: {_f(o.error_rms_n)} N RMS, {_f(o.pp_n)} N p-p" for g, o in gains.items()
        )
        + f". Below 150 1/s it rings ({gains[100.0].osc_hz or 0:.0f} Hz at K_O 100): its lag "
        "is then too close to the contact's mode. Above, velocity noise grows with K_O, and "
        "K_O = 1000 at 1 kHz (K_O dt = 1) is fd1's difference, of the momentum, to the "
        f"figure. The default, {OBSERVER_GAIN:g}, is near the error's minimum, with a "
        "margin from the ringing below.",
        "- **The rate**: the noise of the differences grows with it (fd1 "
        + ", ".join(f"{_f(rates[r]['fd1'].error_rms_n)} N" for r in RATE_POINTS)
        + " at "
        + ", ".join(f"{r:g}" for r in RATE_POINTS)
        + " Hz), the observer's does not ("
        + ", ".join(f"{_f(rates[r]['observer'].error_rms_n)} N" for r in RATE_POINTS)
        + "): its bandwidth is K_O, not the sample rate.",
        f"- **A heavier box than the model** (+30 %: 2.6 kg against 2.0 kg) biases every "
        f"estimate but `exact` by the unmodelled weight, 0.6 kg x 9.81 = {bias:.1f} N: the "
        f"observer's error is {_f(heavy['observer'].error_rms_n)} N RMS, fd1's "
        f"{_f(heavy['fd1'].error_rms_n)} N (the bias and fd1's noise add in quadrature). The "
        "bias is constant and the loop as damped: the verdicts are the same at both mass "
        "errors but for "
        + ("; ".join(split) if split else "none")
        + ". The rule takes a configuration as bounded only if it is at both.",
        "- `desired` and `commanded` stay bounded without a filter although they miss the "
        f"impact (there {_f(at('desired').impact_rms_n)} and "
        f"{_f(at('commanded').impact_rms_n)} N RMS): in the steady contact the box barely "
        "accelerates, so Eq. 21 is the wrist sensors' forces, which the noise enters at "
        f"0.5 N. At 500 Hz commanded saturates {at('commanded', rate_hz=500.0, mass_error=0.3).saturated} "
        "ticks with the mass error.",
        f"- **Bounded at the middle level, both mass errors** (1 kHz, K_O {OBSERVER_GAIN:g}; "
        f"the filter's cutoff in brackets): {listed(True)}. **Not bounded**, which mic_node "
        f"refuses unless `allow_unbounded_estimator: true`: {listed(False)}.",
        (
            "- **The code's table agrees with this study** "
            "(`mic_controller.rules.estimator_policy.TABLE`, below): every configuration run "
            "at the middle level is allowed if and only if it was bounded at both mass errors."
            if not disagreements
            else "- **The code's table disagrees with this study** on: "
            + "; ".join(disagreements)
            + ". Update `mic_controller/rules/estimator_policy.py` from `--policy`."
        ),
        "- **The demo** (`dual_arm_box`, `dual_arm_box_stiff`) now runs with the middle noise "
        "level and the observer; `paper_1dof` keeps `exact`, as the paper's simulations do.",
    ]


def page(outcomes: Sequence[Outcome], wall_s: float, when: str, command: str) -> str:
    grid = [o for o in outcomes if o.case.part == "grid"]
    sweep = [o for o in outcomes if o.case.part == "sweep"]
    noise = ", ".join(f"`{k}` {v:g} {NOISE_UNITS[k]}" for k, v in MIDDLE_NOISE.items())
    runs = len(outcomes)
    return "\n".join(
        [
            "# The contact-force estimators under sensor noise (dual_arm_box, MIC)",
            "",
            "Issue 26, item 4. The controller needs the contact force on the object (Eq. 18-21), "
            "and no robot has the simulator's true one (`exact`): which of the estimators "
            "(`mic_controller.core.estimator`) keep MIC's contact bounded under the sensor noise "
            "a robot has, how close each estimate is, and what a wrong object mass in the "
            "model does. The verdicts decide which estimator configurations mic_node runs "
            "(`mic_controller/rules/estimator_policy.py`, below). Everything here is "
            "regenerated by",
            "",
            "```bash",
            "source tools/env.sh",
            command,
            "```",
            "",
            f"({runs} closed-loop runs of 6 s of sim time, one after the other on one core: "
            f"{wall_s / 60:.0f} min on this 2-core machine at {when}, shared with other "
            "work; a run takes 2.5-4 s of an idle core, 4.5-7 s with a filter, which falls back "
            "to the numpy tick). `--quick` prints the grid's middle noise level and writes "
            "nothing; `--policy` prints the table of the rule the runs imply, as Python; "
            "`--save FILE` keeps the runs and `--load FILE` writes the page from them again. "
            "Package: `src/mic_sim_bridge/mic_sim_bridge/estimator_study.py`; the figures of "
            "every run are in `estimator_study.json` beside this page (the rule's test reads "
            "them).",
            "",
            "## What was run",
            "",
            "- **The loop**: `mic_sim_bridge.inprocess.run`, dual_arm_box (two iiwa carry a "
            "2 kg box through compliant, lightly damped grasps into a wall) with MIC, 6 s at "
            "1 kHz: the plant and the controller code of sim_node + mic_node in one process, "
            "the world scenario's sensor noise added to every measurement as sim_node adds "
            "it (`mic_sim_bridge.sensors.SensorNoise`, seed 7, drawn once per tick).",
            f"- **Noise levels** (standard deviations of the scenario's `sensors:` keys): the "
            f"middle one is issue 26's, {noise} (the twist's angular part: rad/s); half and "
            "double scale them all.",
            "- **Mass error**: 0, and +30 %: the world's box weighs 2.6 kg, the controller's "
            "model 2.0 kg (`--set world.object.mass=2.6`, the world view only).",
            f"- **Estimators**: {', '.join(ESTIMATORS)}, each without a filter and with a "
            "second-order Butterworth low-pass on the estimate at 20 Hz and 50 Hz (exact has "
            "none). 20 Hz is issue 26's try with fd2; 50 Hz lies above the contact's "
            "oscillation mode (17-22 Hz, where the unbounded configurations ring) by 2.5x, "
            "so that its lag there is small, and still removes most of the noise above it. The "
            f"observer with its default gain K_O = {OBSERVER_GAIN:g} 1/s.",
            "- **Sweeps** for the policy's bands, at the middle level and both mass errors: a "
            f"{', '.join(f'{x:g}' for x in SWEEP_FILTERS_HZ)} Hz filter; the observer's K_O = "
            f"{', '.join(f'{x:g}' for x in SWEEP_OBSERVER_GAINS)} 1/s; every estimator "
            f"unfiltered at {', '.join(f'{x:g}' for x in SWEEP_RATES_HZ)} Hz (the physics "
            "step kept at 0.5 ms, the noise per sample the same).",
            f"- {len(grid)} runs in the grid, {len(sweep)} in the sweeps.",
            "",
            "## Definitions",
            "",
            "- **First contact** t_c: the first tick at which the true contact force |f_c| "
            "(the simulator's, without noise) is above zero (`mic_analyze`'s `t_contact_s`).",
            "- **Estimate error**: |F_c_hat - f_c|, the norm of the force part (3 components, "
            "world frame) of the controller's estimate minus the true contact force, per tick. "
            "**Over the contact phase**: its RMS over every tick from t_c to the end of the run "
            "(in contact or not). **At the impact**: its RMS (and maximum) over the first "
            f"{IMPACT_S * 1e3:g} ms from t_c.",
            "- **Peak-to-peak**: max - min of |f_c| in the last 30 % of the run (4.2-6 s, "
            "`mic_analyze`'s window), with its dominant frequency when at least 1 N, and the "
            "contacts that begin in it (a bouncing box makes several).",
            "- **Saturated ticks**: ticks at which any joint effort was clipped to its limit.",
            f"- **Bounded**: no saturated tick and a peak-to-peak of at most {PP_BOUND_N:g} N. A "
            "configuration is allowed by mic_node if it is bounded at the middle noise level "
            "at both mass errors.",
            "",
            "## Results",
            "",
            "![The estimators under noise](img/estimator_study.png)",
            "",
            "Top: the estimate error over the contact phase and the closed-loop peak-to-peak, "
            "against the noise level (no mass error; the dashed lines are the 2 N target and "
            "bound). Bottom, at the middle level: the estimates at the impact, and the "
            "closed-loop contact force of a bounded and two unbounded configurations.",
            "",
            "## Conclusions",
            "",
            *conclusions(outcomes),
            "",
            "## The rule mic_node applies (`mic_controller.rules.estimator_policy`)",
            "",
            "A fixed table, not a guess about the world's noise (the controller cannot see "
            "`world:`): a configuration is (estimator, filter cutoff, the rate the estimator "
            "samples at, the observer's gain), and the first row whose bands hold it decides; "
            "one that no row holds was not studied and is refused. A band between two "
            "studied points is allowed only if both ends were bounded (the assumption: along "
            "a band the lag and the noise let through change monotonically, so the worst case "
            "lies at an end); rates are the studied ones, 1 % either side. `exact` is allowed "
            "everywhere: it is the simulator's truth, which no robot has. mic_node refuses a "
            "refused configuration at start with one line, such as",
            "",
            "    mic_node: parameter 'estimator': "
            + estimator_policy.refusal(
                estimator_policy.Config("fd2", None, RATE_HZ),
                estimator_policy.decide(estimator_policy.Config("fd2", None, RATE_HZ)),
            ),
            "",
            "unless `allow_unbounded_estimator: true` (mic_run: `--allow-unbounded-estimator`) "
            "lets it run, for a comparison; mic_node then logs why at start.",
            "",
            *policy_table(),
            "",
            "## Every run",
            "",
            *table(outcomes),
            "",
        ]
    )


# ----------------------------------------------------------------------------- the plot
def plot(outcomes: Sequence[Outcome], path: Path) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.ticker import NullFormatter  # noqa: PLC0415

    fig, axes = plt.subplots(2, 2, figsize=(13, 9))
    scales = list(NOISE_LEVELS.values())
    lines = [(e, None) for e in ESTIMATORS if e != "exact"] + [
        (e, 50.0) for e in ("fd1", "fd3", "observer")
    ]
    colors = dict(zip(ESTIMATORS, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    for est, f in lines:
        rows = [find(outcomes, est, f, n) for n in NOISE_LEVELS]
        style = "-o" if f is None else ":s"
        label = est if f is None else f"{est} @ {f:g} Hz"
        err = [o.error_rms_n if o.error_rms_n is not None else np.nan for o in rows]
        pp = [max(o.pp_n, 1e-3) if o.pp_n is not None else np.nan for o in rows]
        axes[0, 0].plot(scales, err, style, color=colors[est], label=label)
        axes[0, 1].plot(scales, pp, style, color=colors[est], label=label)
    for ax, ylabel, level in (
        (axes[0, 0], "estimate error, RMS over the contact phase [N]", TARGET_OBSERVER_RMS_N),
        (axes[0, 1], "|f_c| peak-to-peak, last 30 % [N]", PP_BOUND_N),
    ):
        ax.axhline(level, color="k", ls="--", lw=0.8)
        ax.set(xscale="log", yscale="log", xlabel="noise level (x the middle one)", ylabel=ylabel)
        ax.set_xticks(scales, [f"{s:g}" for s in scales])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=9, fontsize=8, bbox_to_anchor=(0.5, 0.965))
    axes[0, 0].set_title("estimate error (no mass error)")
    axes[0, 1].set_title("closed-loop contact force, last 30 % (no mass error)")
    exact = find(outcomes, "exact")
    if exact.trace and exact.t_contact_s is not None:
        t = np.asarray(exact.trace["t"])
        t0 = exact.t_contact_s
        near = (t >= t0 - 0.02) & (t <= t0 + 0.2)
        ax = axes[1, 0]
        ax.plot(t[near] - t0, np.asarray(exact.trace["force"])[near], "k", lw=2, label="true |f_c|")
        for est in ("fd1", "fd3", "observer"):
            o = find(outcomes, est)
            if o.trace and o.t_contact_s is not None:
                tt = np.asarray(o.trace["t"]) - o.t_contact_s
                m = (tt >= -0.02) & (tt <= 0.2)
                ax.plot(
                    tt[m],
                    np.asarray(o.trace["estimate"])[m],
                    color=colors[est],
                    lw=0.8,
                    label=f"|F_c_hat| {est}",
                )
        ax.axvspan(0.0, IMPACT_S, color="0.9")
        ax.set(
            xlabel="time from first contact [s]",
            ylabel="contact force [N]",
            title="the impact (middle noise; shaded: the 50 ms of the impact error)",
        )
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    ax = axes[1, 1]
    for est, f, color in (
        ("fd1", 20.0, "0.6"),
        ("fd2", None, colors["fd2"]),
        ("observer", None, colors["observer"]),
    ):
        o = find(outcomes, est, f)
        if o.trace:
            ax.plot(o.trace["t"], o.trace["force"], color=color, lw=0.8, label=o.case.label)
    ax.axvspan(0.7 * 6.0, 6.0, color="0.93")
    ax.set(
        xlabel="time [s]",
        ylabel="true |f_c| [N]",
        xlim=(1.5, 6.0),
        title="closed loop (middle noise; shaded: the last 30 %)",
    )
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.suptitle("dual_arm_box, MIC: contact-force estimators under sensor noise")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.95))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def save_runs(path: Path, outcomes: Sequence[Outcome], wall_s: float, when: str) -> None:
    """The runs (with their traces) as plain data, for :func:`load_runs`."""
    runs = [
        {**{k: v for k, v in vars(o).items() if k != "case"}, "case": asdict(o.case)}
        for o in outcomes
    ]
    path.write_bytes(pickle.dumps({"runs": runs, "wall_s": wall_s, "when": when}))


def load_runs(path: Path) -> tuple[list[Outcome], float, str]:
    data = pickle.loads(path.read_bytes())
    outcomes = [Outcome(**{**run, "case": Case(**run["case"])}) for run in data["runs"]]
    return outcomes, data["wall_s"], data["when"]


def json_text(records: dict[str, Any]) -> str:
    """``records`` as JSON, a run per line."""
    head = {k: v for k, v in records.items() if k != "runs"}
    text = json.dumps(head, indent=1)[:-2]
    runs = ",\n".join("  " + json.dumps(r) for r in records["runs"])
    return f'{text},\n "runs": [\n{runs}\n ]\n}}\n'


# ----------------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    parser = exit_codes.UsageParser(prog="estimator_study", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs"), help="folder (default: docs/)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="the middle noise level of the grid only, printed; writes nothing",
    )
    parser.add_argument("--json", action="store_true", help="also print the figures as JSON")
    parser.add_argument(
        "--policy",
        action="store_true",
        help="print the table of mic_controller.rules.estimator_policy the runs imply",
    )
    parser.add_argument(
        "--save", type=Path, default=None, help="also keep the runs (traces too) in this file"
    )
    parser.add_argument(
        "--load",
        type=Path,
        default=None,
        help="write the page from the runs kept by --save instead of running them again",
    )
    args = parser.parse_args(argv)
    cases = grid_cases() + sweep_cases()
    if args.quick:
        cases = [c for c in cases if c.part == "grid" and c.noise == "middle"]

    def progress(k: int, o: Outcome) -> None:
        print(
            f"[{k + 1}/{len(cases)}] {o.case.label}, {o.case.noise}, mass {_pct(o.case.mass_error)}: "
            f"error {_f(o.error_rms_n)} N, p-p {_f(o.pp_n)} N, saturated {o.saturated}, "
            f"{'bounded' if o.bounded else 'unbounded'} ({o.wall_s:.1f} s)",
            file=sys.stderr,
            flush=True,
        )

    try:
        if args.load is not None:
            outcomes, wall, when = load_runs(args.load)
        else:
            start = time.perf_counter()
            outcomes = run_all(cases, progress)
            wall = time.perf_counter() - start
            when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    except KeyboardInterrupt:
        return exit_codes.INTERRUPTED
    except (OSError, pickle.UnpicklingError, KeyError, TypeError) as exc:
        print(f"estimator_study: --load {args.load}: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    except ScenarioError as exc:
        print(f"estimator_study: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    records = {
        "scenario": SCENARIO,
        "law": LAW,
        "middle_noise": MIDDLE_NOISE,
        "noise_levels": NOISE_LEVELS,
        "impact_s": IMPACT_S,
        "pp_bound_n": PP_BOUND_N,
        "wall_s": round(wall, 1),
        "generated": when,
        "runs": [o.record() for o in outcomes],
    }
    if args.json:
        print(json.dumps(records, indent=1))
    if args.policy:
        print(policy_source(policy_rows(outcomes)))
    if args.quick:
        print("\n".join(table(outcomes)))
        return exit_codes.OK
    command = "python -m mic_sim_bridge.estimator_study --out docs/"
    try:
        if args.save is not None:
            save_runs(args.save, outcomes, wall, when)
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "estimator_study.md").write_text(page(outcomes, wall, when, command))
        plot(outcomes, args.out / "img" / "estimator_study.png")
        (args.out / "estimator_study.json").write_text(json_text(records))
    except OSError as exc:
        print(f"estimator_study: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    print(
        f"estimator_study: {len(outcomes)} runs in {wall:.0f} s; wrote {args.out}/estimator_study.md, "
        f"{args.out}/img/estimator_study.png, {args.out}/estimator_study.json",
        file=sys.stderr,
    )
    return exit_codes.OK


if __name__ == "__main__":
    sys.exit(main())
