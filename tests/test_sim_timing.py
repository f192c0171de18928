"""sim_node's real-time timing report: jitter percentiles and histogram from tick start times."""

from __future__ import annotations

import pytest

from mic_sim_bridge.sim_node import JITTER_BINS_MS, timing_report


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
    assert report["jitter_s"]["p99"] == pytest.approx(0.0, abs=1e-9)
    assert report["histogram_ms"]["edges"][-1] is None  # the open last bin, JSON-friendly


def test_an_empty_run_reports_no_percentiles() -> None:
    report = timing_report([], 1e-3, late=0)
    assert report["ticks"] == 0 and report["jitter_s"] == {"max": None}
