"""Which contact-force estimator configurations mic_node runs: a fixed table from the
estimator study (docs/estimator_study.md), not a guess about the world's noise (the controller
cannot see ``world:``).

A configuration is (estimator, the estimate's low-pass cutoff or none, the rate the estimator
samples at, and for the observer its gain K_O). The first row of :data:`TABLE` whose bands
hold it decides; a configuration that no row holds was not studied and is refused too. A
band between two studied points is allowed only where the study found both ends bounded (the
assumption: along a band the lag of the filter or the observer and the noise it lets through
change monotonically, so the worst case lies at an end); each row names the figures it rests
on. Bounded, in the study: on dual_arm_box with MIC at issue 26's middle sensor noise level
(joints 1e-4 rad, 1e-3 rad/s; wrists 0.5 N, 0.05 N m; object 1e-4 m, 1e-4 rad, 1e-3 m/s), at
object mass errors 0 and +30 % alike, no saturated tick and at most 2 N peak-to-peak of
contact force in the last 30 % of the run. The rule is about the estimator and holds for
every law (the study's is MIC).

``exact`` is always allowed: it is the simulator's true contact wrench (/sim/contact_wrench),
with no noise and no lag, which no robot has (the study runs it as the reference). It takes
no filter (a cutoff given with it is ignored, as the estimator ignores it).

mic_node refuses a configuration the table refuses at start, with one line that says why and
names the study, unless parameter ``allow_unbounded_estimator`` is true (for comparisons:
the line is then a warning, logged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

STUDY = "docs/estimator_study.md"
INF = math.inf
Band = tuple[float, float]  # [low, high], both included

ANY: Band = (0.0, INF)


@dataclass(frozen=True)
class Config:
    """An estimator configuration: ``filter_hz`` None is no filter; ``rate_hz`` the rate the
    estimator gets samples at [Hz]; ``observer_gain`` K_O [1/s] (read for the observer only)."""

    estimator: str
    filter_hz: float | None
    rate_hz: float
    observer_gain: float = 200.0


@dataclass(frozen=True)
class Row:
    """Configurations of ``estimator`` with a cutoff in ``filter_hz`` (None: no filter), a rate
    in ``rate_hz`` and, for the observer, a gain in ``observer_gain``: allowed or not, why."""

    estimator: str
    filter_hz: Band | None
    rate_hz: Band
    observer_gain: Band
    allowed: bool
    reason: str

    def holds(self, config: Config) -> bool:
        if config.estimator != self.estimator:
            return False
        if (self.filter_hz is None) != (config.filter_hz is None):
            return False
        if (
            self.filter_hz is not None
            and config.filter_hz is not None
            and not _within(config.filter_hz, self.filter_hz)
        ):
            return False
        if not _within(config.rate_hz, self.rate_hz):
            return False
        return config.estimator != "observer" or _within(config.observer_gain, self.observer_gain)


def _within(x: float, band: Band) -> bool:
    return band[0] <= x <= band[1]


@dataclass(frozen=True)
class Decision:
    allowed: bool
    reason: str
    row: Row | None  # None: no row holds the configuration (not studied)


# The study's verdicts (docs/estimator_study.md), written by
# `python -m mic_sim_bridge.estimator_study --policy`; the figures are those of the middle
# noise level, the worse of the two mass errors (tests/rules/test_rules_estimator_policy.py
# holds every studied point to the study's data, docs/estimator_study.json). Rate bands are
# the studied rates with 1 % of tolerance; the allowed rows come first in each estimator's, so
# that a refused band's end that an allowed band shares is allowed.
# fmt: off
TABLE: tuple[Row, ...] = (
    Row("exact", None, ANY, ANY, True, "the simulator's true contact wrench: no noise, no lag (no robot has it)"),
    Row("fd1", None, (495.0, 2020.0), ANY, True, "bounded: 500 Hz: 0.68 N p-p; 1000 Hz: 0.58 N p-p; 2000 Hz: 0.34 N p-p"),
    Row("fd1", (50.0, INF), (990.0, 1010.0), ANY, True, "bounded: 50 Hz filter: 0.68 N p-p; 100 Hz filter: 0.63 N p-p"),
    Row("fd1", (0.0, 50.0), (990.0, 1010.0), ANY, False, "20 Hz filter: 59.00 N p-p at 20 Hz"),
    Row("fd2", (50.0, 100.0), (990.0, 1010.0), ANY, True, "bounded: 50 Hz filter: 1.05 N p-p; 100 Hz filter: 1.03 N p-p"),
    Row("fd2", None, (495.0, 505.0), ANY, False, "500 Hz: 1.65 N p-p at 12 Hz, 58 of 3000 ticks saturated (+30 % mass)"),
    Row("fd2", None, (990.0, 1010.0), ANY, False, "14.27 N p-p at 10 Hz, 4418 of 6000 ticks saturated"),
    Row("fd2", None, (1980.0, 2020.0), ANY, False, "2000 Hz: 133 N p-p at 1 Hz, 11934 of 12000 ticks saturated"),
    Row("fd2", (0.0, 50.0), (990.0, 1010.0), ANY, False, "20 Hz filter: 58.72 N p-p at 20 Hz"),
    Row("fd2", (100.0, INF), (990.0, 1010.0), ANY, False, "no filter: 14.27 N p-p at 10 Hz, 4418 of 6000 ticks saturated"),
    Row("fd3", None, (495.0, 2020.0), ANY, True, "bounded: 500 Hz: 0.68 N p-p; 1000 Hz: 0.57 N p-p; 2000 Hz: 0.34 N p-p"),
    Row("fd3", (50.0, INF), (990.0, 1010.0), ANY, True, "bounded: 50 Hz filter: 0.68 N p-p; 100 Hz filter: 0.62 N p-p"),
    Row("fd3", (0.0, 50.0), (990.0, 1010.0), ANY, False, "20 Hz filter: 58.94 N p-p at 20 Hz"),
    Row("observer", None, (495.0, 2020.0), (200.0, 200.0), True, "bounded: 500 Hz: 0.74 N p-p; 1000 Hz: 0.64 N p-p; 2000 Hz: 0.35 N p-p"),
    Row("observer", None, (990.0, 1010.0), (150.0, 1000.0), True, "bounded: K_O 150: 0.64 N p-p; K_O 200: 0.64 N p-p; K_O 400: 0.60 N p-p; K_O 1000: 0.58 N p-p"),
    Row("observer", (100.0, INF), (990.0, 1010.0), (200.0, 200.0), True, "bounded: 100 Hz filter: 0.69 N p-p"),
    Row("observer", None, (990.0, 1010.0), (0.0, 150.0), False, "K_O 100: 21.19 N p-p at 22 Hz"),
    Row("observer", (0.0, 100.0), (990.0, 1010.0), ANY, False, "20 Hz filter: 68.65 N p-p at 18 Hz; 50 Hz filter: 41.86 N p-p at 22 Hz (+30 % mass)"),
    Row("desired", None, (495.0, 2020.0), ANY, True, "bounded: 500 Hz: 0.55 N p-p; 1000 Hz: 0.47 N p-p; 2000 Hz: 0.32 N p-p"),
    Row("desired", (50.0, INF), (990.0, 1010.0), ANY, True, "bounded: 50 Hz filter: 0.54 N p-p; 100 Hz filter: 0.51 N p-p"),
    Row("desired", (0.0, 50.0), (990.0, 1010.0), ANY, False, "20 Hz filter: 338 N p-p at 12 Hz, 1970 of 6000 ticks saturated (+30 % mass)"),
    Row("commanded", None, (990.0, 2020.0), ANY, True, "bounded: 1000 Hz: 0.88 N p-p; 2000 Hz: 0.57 N p-p"),
    Row("commanded", None, (495.0, 505.0), ANY, False, "500 Hz: 0.89 N p-p, 8 of 3000 ticks saturated (+30 % mass)"),
    Row("commanded", ANY, (990.0, 1010.0), ANY, False, "20 Hz filter: 1,029 N p-p at 12 Hz, 5411 of 6000 ticks saturated (+30 % mass); 50 Hz filter: 1,552 N p-p at 2 Hz, 5498 of 6000 ticks saturated (+30 % mass); 100 Hz filter: 593 N p-p at 2 Hz, 5238 of 6000 ticks saturated (+30 % mass)"),
)
# fmt: on


def normalized(config: Config) -> Config:
    """``config`` as the estimator runs it: ``exact`` takes no filter."""
    if config.estimator == "exact" and config.filter_hz is not None:
        return Config("exact", None, config.rate_hz, config.observer_gain)
    return config


def decide(config: Config) -> Decision:
    """The first row of :data:`TABLE` that holds ``config``; refused if none does."""
    config = normalized(config)
    for row in TABLE:
        if row.holds(config):
            return Decision(row.allowed, row.reason, row)
    return Decision(False, "not in the study", None)


def describe(config: Config) -> str:
    """``fd2 without a filter at 1000 Hz``, ``observer (K_O 200 1/s) with a 50 Hz filter ...``."""
    config = normalized(config)
    name = config.estimator
    if config.estimator == "observer":
        name += f" (K_O {config.observer_gain:g} 1/s)"
    filt = (
        "without a filter" if config.filter_hz is None else f"with a {config.filter_hz:g} Hz filter"
    )
    return f"{name} {filt} at {config.rate_hz:g} Hz"


def band_text(band: Band | None, unit: str, none: str = "-", strict: bool = False) -> str:
    """A band for the tables: ``none``, ``any``, ``50-100 Hz``, ``>= 150 1/s``; ``strict``
    for a refused row, whose ends an allowed row before it takes (``< 50 Hz``)."""
    if band is None:
        return none
    low, high = band
    if low <= 0.0 and high == INF:
        return "any"
    if high == INF:
        return f"{'>' if strict else '>='} {low:g} {unit}"
    if low <= 0.0:
        return f"{'<' if strict else '<='} {high:g} {unit}"
    if low == high:
        return f"{low:g} {unit}"
    return f"{low:g}-{high:g} {unit}" + (" (ends excluded)" if strict else "")


def rate_text(band: Band) -> str:
    """A rate band of the table, as the studied rates it spans: ``1000 Hz``, ``500-2000 Hz``
    (each with its 1 % of tolerance)."""
    if band == ANY:
        return "any"
    low, high = round(band[0] / 0.99, 3), round(band[1] / 1.01, 3)
    return f"{low:g} Hz" if low == high else f"{low:g}-{high:g} Hz"


def refusal(config: Config, decision: Decision) -> str:
    """mic_node's one line for a refused configuration."""
    return (
        f"{describe(config)} is not shown bounded under sensor noise by {STUDY} (at issue "
        f"26's middle level: {decision.reason}); allow_unbounded_estimator:=true runs it "
        "anyway, for comparisons"
    )


def allowance(config: Config, decision: Decision) -> str:
    """The warning mic_node logs when ``allow_unbounded_estimator`` lets a refused one run."""
    return (
        f"allow_unbounded_estimator: running estimator {describe(config)}, which {STUDY} does "
        f"not show bounded under sensor noise ({decision.reason}): for comparisons only"
    )


def check(config: Config, allow_unbounded: bool) -> str | None:
    """None when the table allows ``config``; the warning to log when it does not but
    ``allow_unbounded`` does; ValueError with the refusal line otherwise."""
    decision = decide(config)
    if decision.allowed:
        return None
    if allow_unbounded:
        return allowance(config, decision)
    raise ValueError(refusal(config, decision))
