"""Effort saturation to the model's limits, reported per joint."""

from __future__ import annotations

import numpy as np

from mic_controller.core.validation import BoolArray, FloatArray


def saturate(effort: FloatArray, limit: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Clip ``effort`` to [-limit, limit] element-wise; return (clipped, which joints were clipped).

    A non-positive limit means "no limit" for that joint (URDFs without an effort limit).
    """
    bounded = limit > 0.0
    clipped = np.where(bounded, np.clip(effort, -limit, limit), effort)
    return clipped, bounded & (np.abs(effort) > limit)
