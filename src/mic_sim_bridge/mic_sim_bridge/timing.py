"""Durations measured per tick in constant memory: a fixed-bin histogram with percentiles.

ROS-free. sim_node counts every tick's sensor-to-command time in one, and real-time mode's
tick jitter in another (:class:`TickTiming`), so that a run of any length (the 10-minute
soak: 600,000 ticks) reports exact counts and percentiles to within one bin without keeping
a list that grows with the run.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import Any

import numpy as np


class DurationHistogram:
    """Durations [s] counted in bins of ``resolution_s`` up to ``limit_s``, and one bin for
    all beyond; the count, mean and maximum are exact, percentiles are bin midpoints."""

    def __init__(self, resolution_s: float = 5e-6, limit_s: float = 0.1) -> None:
        if not (resolution_s > 0.0 and limit_s > resolution_s):
            raise ValueError(f"need 0 < resolution_s < limit_s, got {resolution_s}, {limit_s}")
        self.resolution_s = resolution_s
        self._counts = np.zeros(round(limit_s / resolution_s) + 1, dtype=np.int64)
        self._last = len(self._counts) - 1
        self.count = 0
        self.total_s = 0.0
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        """Count one duration (negative or non-finite ones are not durations: ignored)."""
        if not seconds >= 0.0 or math.isinf(seconds):
            return
        self._counts[min(int(seconds / self.resolution_s), self._last)] += 1
        self.count += 1
        self.total_s += seconds
        self.max_s = max(self.max_s, seconds)

    def percentile(self, q: float) -> float | None:
        """The ``q``-th percentile [s] (0 < q <= 100), to within half a bin; None if empty.
        Beyond ``limit_s`` it is the maximum."""
        if not self.count:
            return None
        # ceil(q / 100 * count) in integers: in floats 99.9 / 100 * 1000 is 1000.0000000000001.
        rank = max(1, -(-round(q * 1000) * self.count // 100_000))
        k = int(np.searchsorted(np.cumsum(self._counts), rank))
        if k >= self._last:
            return self.max_s
        return min((k + 0.5) * self.resolution_s, self.max_s)

    def summary(self) -> dict[str, Any]:
        """count, mean, p50, p90, p99, p99.9 and max [s] (None where empty), and the bin."""
        pct = {f"p{q:g}": self.percentile(q) for q in (50, 90, 99, 99.9)}
        return {
            "count": self.count,
            "mean": self.total_s / self.count if self.count else None,
            **pct,
            "max": self.max_s if self.count else None,
            "resolution_s": self.resolution_s,
        }


# The jitter histogram's bins [ms] in reports (the last is open).
JITTER_BINS_MS = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, math.inf)


class TickTiming:
    """Real-time tick starts [s, monotonic] in, tick jitter |start_k - start_(k-1) - period|
    out: percentiles (to 5 us) and counts over ``JITTER_BINS_MS``, in constant memory."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.ticks = 0
        self.jitter = DurationHistogram(resolution_s=5e-6, limit_s=0.1)
        self._edges_s = [e * 1e-3 for e in JITTER_BINS_MS]
        self._bins = [0] * (len(JITTER_BINS_MS) - 1)
        self._last: float | None = None

    def add_start(self, start_s: float) -> None:
        self.ticks += 1
        if self._last is not None:
            jitter = abs(start_s - self._last - self.period_s)
            self.jitter.add(jitter)
            self._bins[min(bisect.bisect_right(self._edges_s, jitter), len(self._bins)) - 1] += 1
        self._last = start_s

    def report(self, late: int) -> dict[str, Any]:
        """The ticks, the ``late`` ones among them, jitter percentiles [s] and histogram."""
        s = self.jitter.summary()
        pct = {k: s[k] for k in ("p50", "p90", "p99", "p99.9")} if s["count"] else {}
        return {
            "ticks": self.ticks,
            "period_s": self.period_s,
            "ticks_late": late,
            "late_fraction": late / max(1, self.ticks),
            "jitter_s": {**pct, "max": s["max"]},
            "histogram_ms": {
                "edges": [e if math.isfinite(e) else None for e in JITTER_BINS_MS],
                "counts": list(self._bins),
            },
        }


def timing_report(tick_starts: Sequence[float], period_s: float, late: int) -> dict[str, Any]:
    """:meth:`TickTiming.report` of the tick starts ``tick_starts`` [s]."""
    timing = TickTiming(period_s)
    for start in tick_starts:
        timing.add_start(start)
    return timing.report(late)
