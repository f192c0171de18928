"""The metric functions and the streaming accumulators, on arrays with known answers."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mic_controller.analysis import metrics as m
from mic_controller.analysis.streaming import Column, Signal

DT = 1e-3


def test_contact_begins_at_the_first_non_zero_force() -> None:
    t = np.arange(0.0, 5.0, DT)
    f = np.where(t >= 2.5 - 1e-12, -100.0, 0.0)
    assert m.first_time_above(t, f) == 2.5
    assert m.first_time_above(t, np.zeros_like(t)) is None
    assert m.first_time_above(t, np.where(t > 1.0, -0.5, 0.0), threshold=1.0) is None


def test_contact_onsets_count_every_new_touch() -> None:
    t = np.arange(10, dtype=np.float64)
    f = np.array([0, -1, -1, 0, 0, -2, 0, -3, -3, 0], dtype=float)
    assert list(m.contact_onsets(t, f)) == [1.0, 5.0, 7.0]


def test_the_rms_of_a_sine_over_whole_periods_is_its_amplitude_over_root_two() -> None:
    t = np.arange(0.0, 2.0, DT)
    assert math.isclose(m.rms(0.3 * np.sin(2 * np.pi * 5.0 * t)), 0.3 / math.sqrt(2), rel_tol=1e-12)
    assert math.isnan(m.rms(np.zeros(0)))


def test_peak_to_peak_and_the_dominant_frequency_of_a_noisy_oscillation() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(7.0, 10.0, DT)
    f = -80.0 + 6.0 * np.sin(2 * np.pi * 7.3 * t) + rng.normal(0.0, 0.3, t.size)
    assert 12.0 < m.peak_to_peak(f) < 14.0
    freq = m.oscillation_frequency(t, f)
    assert freq is not None and abs(freq - 7.3) < 0.05


def test_a_force_that_barely_moves_does_not_oscillate() -> None:
    t = np.arange(7.0, 10.0, DT)
    assert m.oscillation_frequency(t, -50.0 + 0.4 * np.sin(2 * np.pi * 3.0 * t)) is None
    assert m.oscillation_frequency(t[:5], 10.0 * np.sin(t[:5])) is None  # too few samples


def test_the_default_window_is_7_to_10_s_or_the_last_30_percent() -> None:
    assert m.default_window(10.0) == (7.0, 10.0)
    assert m.default_window(30.0) == (7.0, 10.0)
    assert m.default_window(5.0) == (3.5, 5.0)


def test_missed_ticks_are_counted_from_gaps_in_the_stamps() -> None:
    stamps = np.arange(100, dtype=np.int64) * 1_000_000
    kept = np.delete(stamps, [10, 11, 12, 50])
    assert m.missed_ticks(kept) == (4, 2, 1_000_000)
    assert m.missed_ticks(stamps) == (0, 0, 1_000_000)
    repeated = np.concatenate([stamps[:5], stamps[4:]])  # a repeated stamp is not a gap
    assert m.missed_ticks(repeated)[0] == 0


def test_stamps_are_matched_exactly_even_unsorted() -> None:
    reference = np.array([30, 10, 20, 40], dtype=np.int64)
    query = np.array([10, 25, 40, 30], dtype=np.int64)
    iq, ir = m.match_stamps(reference, query)
    assert list(iq) == [0, 2, 3]
    assert list(reference[ir]) == [10, 40, 30]
    assert list(m.latest_before(np.array([10, 20, 30]), np.array([5, 20, 29, 99]))) == [-1, 1, 1, 2]


def test_jitter_of_a_perfect_clock_is_zero() -> None:
    times = np.arange(1000, dtype=np.int64) * 1_000_000
    j = m.interval_jitter(times)
    assert math.isclose(j["mean_s"], 1e-3) and j["std_s"] == 0.0 and j["max_dev_s"] == 0.0


@settings(max_examples=30, deadline=None)
@given(
    values=st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=300),
    cuts=st.lists(st.integers(0, 300), max_size=6),
)
def test_a_signal_fed_in_any_batches_gives_the_statistics_of_all_its_samples(
    values: list[float], cuts: list[int]
) -> None:
    y = np.array(values)
    t = np.asarray(np.arange(len(y)) * DT, dtype=np.float64)
    sig = Signal("s", "N", ["x"], keep_full=True, max_trace=16)
    edges = sorted({0, len(y), *(c for c in cuts if c < len(y))})
    for a, b in itertools.pairwise(edges):
        sig.add(t[a:b], y[a:b])
    assert sig.count == len(y)
    assert math.isclose(float(sig.rms()[0]), m.rms(y), rel_tol=1e-9, abs_tol=1e-12)
    assert sig.max[0] == y.max() and sig.min[0] == y.min() and sig.last[0] == y[-1]
    full_t, full_y = sig.full()
    assert np.array_equal(full_y[:, 0], y) and np.array_equal(full_t, t)
    trace_t, trace_y = sig.trace()
    assert len(trace_t) <= 16
    stride = round(trace_t[1] / DT) if len(trace_t) > 1 else 1
    assert np.array_equal(trace_y[:, 0], y[::stride][: len(trace_t)])  # every stride-th sample


def test_a_column_joins_its_parts_in_order() -> None:
    col = Column(np.int64)
    col.add(np.array([1, 2]))
    col.add(np.array([], dtype=np.int64))
    col.add(np.array([3]))
    assert list(col.values) == [1, 2, 3] and len(col) == 3
