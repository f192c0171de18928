"""Effort saturation: clipped to the limits, non-positive limits meaning none, reported per joint."""

from __future__ import annotations

import numpy as np
import pytest

from mic_controller.core.saturation import Saturation, saturate


def reference(effort: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The definition: np.clip where a limit is set, the effort itself elsewhere."""
    bounded = limit > 0.0
    clipped = np.where(bounded, np.clip(effort, -limit, limit), effort)
    return clipped, bounded & (np.abs(effort) > limit)


LIMITS = [
    np.array([1.0, 0.0, 2.0, -1.0, 5.0]),
    np.full(5, 0.5),
    np.zeros(5),
    np.array([np.inf, 1.0, np.nan, 3.0, 1e-9]),
]


@pytest.mark.parametrize("limit", LIMITS)
def test_saturate_clips_to_the_limits_and_reports_the_clipped_joints(limit: np.ndarray) -> None:
    rng = np.random.default_rng(0)
    keep = Saturation()
    for _ in range(50):
        effort = 3.0 * rng.normal(size=5)
        want_clipped, want_mask = reference(effort, limit)
        for clipped, mask in (saturate(effort, limit), keep(effort, limit)):
            np.testing.assert_array_equal(clipped, want_clipped)
            np.testing.assert_array_equal(mask, want_mask)
            assert mask.dtype == bool


def test_kept_bounds_follow_limits_that_are_edited_or_replaced() -> None:
    keep = Saturation()
    effort = np.array([2.0, -3.0, 0.5])
    limit = np.array([1.0, 1.0, 1.0])
    np.testing.assert_array_equal(keep(effort, limit)[0], [1.0, -1.0, 0.5])
    limit[1] = 0.0  # edited in place: joint 1 is no longer limited
    np.testing.assert_array_equal(keep(effort, limit)[0], [1.0, -3.0, 0.5])
    np.testing.assert_array_equal(keep(effort, np.array([0.1, 5.0, 0.2]))[0], [0.1, -3.0, 0.2])
