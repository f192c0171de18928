"""Effort saturation to the model's limits, reported per joint."""

from __future__ import annotations

import numpy as np

from mic_controller.core.validation import BoolArray, FloatArray


def clip_bounds(limit: FloatArray) -> FloatArray:
    """The effort limits as clip bounds: +inf where a joint has none (a non-positive limit)."""
    return np.where(limit > 0.0, limit, np.inf)


def saturate(effort: FloatArray, limit: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Clip ``effort`` to [-limit, limit] element-wise; return (clipped, which joints were clipped).

    A non-positive limit means "no limit" for that joint (URDFs without an effort limit).
    """
    bound = clip_bounds(limit)
    return _clip(effort, -bound, bound)


def _clip(effort: FloatArray, lower: FloatArray, upper: FloatArray) -> tuple[FloatArray, BoolArray]:
    """np.clip(effort, lower, upper) (the same: maximum, then minimum) and |effort| > upper."""
    return np.minimum(np.maximum(effort, lower), upper), np.abs(effort) > upper


class Saturation:
    """:func:`saturate` for one arm, called every tick: the clip bounds are kept, and
    recomputed only when the limits change (they may be replaced or edited at any time)."""

    def __init__(self) -> None:
        self._key: tuple[object, ...] | None = None
        self._lower = self._upper = np.zeros(0)

    def __call__(self, effort: FloatArray, limit: FloatArray) -> tuple[FloatArray, BoolArray]:
        if type(limit) is not np.ndarray:
            return saturate(effort, limit)
        self.upper(limit)
        return _clip(effort, self._lower, self._upper)

    def upper(self, limit: FloatArray) -> FloatArray:
        """The upper clip bounds of the float array ``limit`` (see :func:`clip_bounds`), kept
        while ``limit`` keeps its values."""
        key = (limit.dtype, limit.shape, limit.tobytes())
        if key != self._key:
            self._upper = clip_bounds(limit)
            self._lower = -self._upper
            self._key = key
        return self._upper
