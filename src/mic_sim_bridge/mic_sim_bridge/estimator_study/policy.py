"""The table of :mod:`mic_controller.rules.estimator_policy` the study's runs imply."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence

from mic_controller.rules import estimator_policy
from mic_sim_bridge.estimator_study.runs import (
    ESTIMATORS,
    FILTERS_HZ,
    OBSERVER_GAIN,
    RATE_HZ,
    SWEEP_FILTERS_HZ,
    SWEEP_OBSERVER_GAINS,
    SWEEP_RATES_HZ,
    Outcome,
    _f,
)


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
