"""sim_node's timing report: real-time jitter percentiles and histogram from tick start times;
the constant-memory histogram of the sensor-to-command times."""

from __future__ import annotations

import numpy as np
import pytest

from mic_sim_bridge.timing import JITTER_BINS_MS, DurationHistogram, timing_report


def test_a_steady_run_has_no_jitter_and_one_late_tick_lands_in_its_bin() -> None:
    period = 1e-3
    starts = [k * period for k in range(1000)]
    steady = timing_report(starts, period, late=0)
    assert steady["ticks"] == 1000 and steady["late_fraction"] == 0.0
    assert steady["jitter_s"]["max"] == pytest.approx(0.0, abs=1e-12)
    assert steady["histogram_ms"]["counts"][0] == 999  # 999 periods, all in the first bin

    # One tick starts 3 ms late: the period before it is 4 ms (jitter 3 ms), the one after it
    # is 1 ms again only if the loop catches up -- here the rest of the run shifts with it.
    shifted = starts[:500] + [s + 3e-3 for s in starts[500:]]
    report = timing_report(shifted, period, late=1)
    counts = report["histogram_ms"]["counts"]
    assert sum(counts) == 999
    bin_of_3ms = next(k for k in range(len(counts)) if JITTER_BINS_MS[k + 1] > 3.0)
    assert counts[bin_of_3ms] == 1 and counts[0] == 998
    assert report["jitter_s"]["max"] == pytest.approx(3e-3)
    assert report["jitter_s"]["p99"] == pytest.approx(0.0, abs=5e-6)  # to within a 5 us bin
    assert report["histogram_ms"]["edges"][-1] is None  # the open last bin, JSON-friendly


def test_an_empty_run_reports_no_percentiles() -> None:
    report = timing_report([], 1e-3, late=0)
    assert report["ticks"] == 0 and report["jitter_s"] == {"max": None}


def test_a_duration_histogram_counts_exactly_and_places_percentiles_within_a_bin() -> None:
    hist = DurationHistogram(resolution_s=1e-5, limit_s=0.01)
    durations = np.random.default_rng(2).uniform(0.0, 2e-3, 10_000)
    for d in durations:
        hist.add(float(d))
    for ignored in (-1e-3, float("nan"), float("inf")):
        hist.add(ignored)
    s = hist.summary()
    assert s["count"] == 10_000 and s["max"] == pytest.approx(durations.max())
    assert s["mean"] == pytest.approx(durations.mean())
    for q in (50, 90, 99, 99.9):
        assert s[f"p{q:g}"] == pytest.approx(np.percentile(durations, q), abs=1e-5)
    hist.add(0.5)  # beyond the limit: the last bin, and the maximum
    assert hist.percentile(100) == 0.5 and hist.summary()["max"] == 0.5
    assert DurationHistogram().summary()["p50"] is None
    with pytest.raises(ValueError, match="resolution_s"):
        DurationHistogram(resolution_s=0.0)


def test_percentiles_take_the_right_rank_on_exact_data() -> None:
    """999 durations of ~1 ms and one of ~90 ms: p99.9 is ~1 ms (rank 999 of 1000), the maximum
    ~90 ms; to within half a bin. (In floats 99.9 / 100 * 1000 rounds up to rank 1000.)"""
    hist = DurationHistogram(resolution_s=1e-5, limit_s=0.1)
    for _ in range(999):
        hist.add(1.0023e-3)  # inside the 10 us bin [1.00, 1.01) ms, off its edges
    hist.add(0.0903)
    for q in (50.0, 99.0, 99.9):
        assert hist.percentile(q) == pytest.approx(1.0023e-3, abs=0.5e-5), q
    assert hist.percentile(100.0) == pytest.approx(0.0903, abs=0.5e-5)
    assert hist.summary()["max"] == 0.0903
