"""Durations measured per tick in constant memory: a fixed-bin histogram with percentiles.

ROS-free. sim_node counts every lockstep tick's sensor-to-command time in one, so that a
run of any length (the 10-minute soak: 600,000 ticks) reports exact counts and percentiles to
within one bin without keeping a list that grows with the run.
"""

from __future__ import annotations

import math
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
        rank = max(1, math.ceil(q / 100.0 * self.count))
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
