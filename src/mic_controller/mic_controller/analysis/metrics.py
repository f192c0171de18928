"""Run metrics as pure functions: numpy arrays in, numbers out (no ROS, no files).

Times are [s], forces [N]. The 1-DOF definitions follow the Sec. IV case study
(``mic_controller.case_study``) so that a recorded run and the ROS-free simulation report
the same keys with the same meaning:

- contact: the contact force is non-zero (|f_c| > ``threshold``, 0 by default: the sim's
  f_c = k_w (x_w - x3) is exactly 0 out of contact);
- the oscillation window: 7-10 s, or the last 30 % of a run shorter than 10 s;
- "oscillates": at least ``MIN_OSCILLATION_SAMPLES`` samples in the window and a
  peak-to-peak of at least ``OSCILLATION_THRESHOLD_N``; its frequency is the largest peak of
  the Hann-windowed, zero-padded spectrum, ignoring everything below one period per window.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

OSCILLATION_THRESHOLD_N = (
    1.0  # peak-to-peak below this [N]: "does not oscillate" (as the case study)
)
MIN_OSCILLATION_SAMPLES = 9
DEFAULT_WINDOW_S = (7.0, 10.0)


def default_window(duration_s: float) -> tuple[float, float]:
    """The oscillation window [s] of a run lasting ``duration_s``: 7-10 s, or its last 30 %."""
    if duration_s >= DEFAULT_WINDOW_S[1]:
        return DEFAULT_WINDOW_S
    return (0.7 * duration_s, duration_s)


def window_mask(t: FloatArray, window: tuple[float, float]) -> NDArray[np.bool_]:
    """Samples with window[0] <= t <= window[1] (1 ns of slack at both ends)."""
    a, b = window
    return np.asarray((t >= a - 1e-9) & (t <= b + 1e-9))


def rms(x: FloatArray) -> float:
    """Root mean square (NaN for no samples)."""
    x = np.asarray(x, dtype=np.float64)
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def peak_to_peak(x: FloatArray) -> float:
    """max - min (NaN for no samples)."""
    return float(np.ptp(x)) if np.size(x) else math.nan


def first_time_above(t: FloatArray, x: FloatArray, threshold: float = 0.0) -> float | None:
    """The first t with |x| > threshold, or None."""
    hits = np.flatnonzero(np.abs(x) > threshold)
    return float(t[hits[0]]) if hits.size else None


def contact_onsets(t: FloatArray, x: FloatArray, threshold: float = 0.0) -> FloatArray:
    """Times at which contact (|x| > threshold) begins, including at the first sample."""
    touching = np.abs(x) > threshold
    starts = np.flatnonzero(touching & ~np.concatenate(([False], touching[:-1])))
    return np.asarray(t[starts], dtype=np.float64)


def sample_period(t: FloatArray) -> float:
    """The median interval between samples [s] (NaN with fewer than two)."""
    return float(np.median(np.diff(t))) if len(t) > 1 else math.nan


def dominant_frequency(x: FloatArray, dt: float) -> float:
    """Frequency [Hz] of the largest spectral peak of ``x`` sampled every ``dt`` [s]
    (mean removed, Hann window, zero-padded; below one period per window excluded)."""
    x = np.asarray(x, dtype=np.float64)
    y = (x - np.mean(x)) * np.hanning(len(x))
    n_fft = max(1 << 16, 1 << (math.ceil(math.log2(len(y))) + 2))
    spectrum = np.abs(np.fft.rfft(y, n_fft))
    freqs = np.fft.rfftfreq(n_fft, dt)
    spectrum[freqs < 1.0 / (len(y) * dt)] = 0.0
    return float(freqs[int(np.argmax(spectrum))])


def oscillation_frequency(
    t: FloatArray, x: FloatArray, threshold: float = OSCILLATION_THRESHOLD_N
) -> float | None:
    """Dominant frequency [Hz] of x(t), or None when it does not oscillate (see the module)."""
    if len(x) < MIN_OSCILLATION_SAMPLES or not peak_to_peak(x) >= threshold:
        return None
    return dominant_frequency(x, sample_period(t))


def missed_ticks(stamps_ns: IntArray, period_ns: int | None = None) -> tuple[int, int, int]:
    """(ticks missing, gaps, nominal period [ns]) in a stamp sequence.

    The nominal period is the median stamp interval unless given; a gap is an interval
    longer than 1.5 periods, and it misses round(interval / period) - 1 ticks. Repeated or
    backwards stamps are not gaps.
    """
    if len(stamps_ns) < 2:
        return 0, 0, int(period_ns or 0)
    d = np.diff(np.asarray(stamps_ns, dtype=np.int64)).astype(np.float64)
    positive = d[d > 0]
    if period_ns is None:
        period_ns = int(np.median(positive)) if positive.size else 0
    if period_ns <= 0:
        return 0, 0, 0
    gaps = d[d > 1.5 * period_ns]
    missed = int(np.sum(np.rint(gaps / period_ns).astype(np.int64) - 1))
    return missed, int(gaps.size), int(period_ns)


def match_stamps(reference: IntArray, query: IntArray) -> tuple[IntArray, IntArray]:
    """Indices (i_query, i_reference) of the query stamps found exactly in ``reference``.

    ``reference`` need not be sorted; when a stamp repeats there, its first occurrence wins.
    """
    reference = np.asarray(reference, dtype=np.int64)
    query = np.asarray(query, dtype=np.int64)
    if reference.size == 0 or query.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.argsort(reference, kind="stable")
    ref_sorted = reference[order]
    pos = np.searchsorted(ref_sorted, query, side="left")
    pos_clipped = np.minimum(pos, len(ref_sorted) - 1)
    found = ref_sorted[pos_clipped] == query
    return np.flatnonzero(found).astype(np.int64), order[pos_clipped[found]].astype(np.int64)


def latest_before(reference_times: IntArray, query_times: IntArray) -> IntArray:
    """For each query time, the index of the latest reference time <= it (-1 if none).

    ``reference_times`` must be sorted.
    """
    return np.searchsorted(reference_times, query_times, side="right").astype(np.int64) - 1


def distribution(x: FloatArray) -> dict[str, float | int]:
    """count, mean, median, p99 and max of ``x`` (NaN statistics when empty)."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"count": 0, "mean": math.nan, "median": math.nan, "p99": math.nan, "max": math.nan}
    return {
        "count": int(x.size),
        "mean": float(np.mean(x)),
        "median": float(np.median(x)),
        "p99": float(np.percentile(x, 99)),
        "max": float(np.max(x)),
    }


def interval_jitter(times_ns: IntArray) -> dict[str, float]:
    """Mean interval, its standard deviation and the largest |interval - mean| [s]."""
    if len(times_ns) < 3:
        return {"mean_s": math.nan, "std_s": math.nan, "max_dev_s": math.nan}
    d = np.diff(np.asarray(times_ns, dtype=np.int64)).astype(np.float64)  # [ns]: exact integers
    mean = float(np.mean(d))
    return {
        "mean_s": mean * 1e-9,
        "std_s": float(np.std(d)) * 1e-9,
        "max_dev_s": float(np.max(np.abs(d - mean))) * 1e-9,
    }
