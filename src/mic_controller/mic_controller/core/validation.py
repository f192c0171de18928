"""Argument checks shared by the core. Each raises ValueError naming the argument and value."""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
_FLOAT64 = np.dtype(np.float64)


def _describe(value: Any) -> str:
    text = (
        np.array2string(np.asarray(value), precision=4, threshold=12)
        if np.ndim(value)
        else repr(value)
    )
    return text if len(text) < 200 else text[:197] + "..."


def sums_finite(vector: FloatArray) -> bool:
    """True when the float sum of ``vector``'s entries is finite: then every entry is. The
    converse fails only when the sum overflows (entries near 1e308), so False means "check
    entry by entry". Cheaper than np.isfinite for a few entries, and no floating-point
    warning can come of it (Python floats)."""
    return math.isfinite(sum(vector.tolist()))


def all_finite(vector: FloatArray) -> bool:
    """Every entry of the 1-D float ``vector`` is finite: :func:`sums_finite`, checked entry
    by entry only when the sum is not finite (it overflows near 1e308)."""
    return sums_finite(vector) or bool(np.all(np.isfinite(vector)))


def as_finite_array(
    name: str, value: ArrayLike, shape: tuple[int, ...] | None = None
) -> FloatArray:
    """``value`` as a float64 array, checked to be finite and (optionally) of ``shape``.

    A ``-1`` in ``shape`` accepts any length along that axis.

    Fast path for what the control tick passes, a float64 array of exactly ``shape``: it is
    returned as it is (as ``np.asarray`` would) when :func:`sums_finite`.
    """
    if (
        type(value) is np.ndarray
        and value.dtype is _FLOAT64
        and value.shape == shape
        and sums_finite(value if value.ndim == 1 else value.ravel())
    ):
        return value
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {_describe(value)}") from exc
    if shape is not None:
        ok = array.ndim == len(shape) and all(
            want in (-1, got) for want, got in zip(shape, array.shape, strict=True)
        )
        if not ok:
            raise ValueError(f"{name} must have shape {shape}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {_describe(array)}")
    return array


def as_positive(name: str, value: float, allow_zero: bool = False) -> float:
    """A finite float > 0 (or >= 0 with ``allow_zero``)."""
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(number) or number < 0.0 or (number == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return number


def as_spd_matrix(
    name: str, value: ArrayLike, size: int, allow_semidefinite: bool = False
) -> FloatArray:
    """A ``size`` x ``size`` symmetric positive-(semi)definite matrix.

    A scalar means that multiple of the identity; a vector of length ``size`` the diagonal.
    """
    array = as_finite_array(name, value)
    if array.ndim == 0:
        array = float(array) * np.eye(size)
    elif array.ndim == 1:
        if array.shape != (size,):
            raise ValueError(f"{name} diagonal must have {size} entries, got {array.shape[0]}")
        array = np.diag(array)
    elif array.shape != (size, size):
        raise ValueError(
            f"{name} must be a scalar, a {size}-vector or {size}x{size}, got shape {array.shape}"
        )
    if not np.allclose(array, array.T, rtol=1e-9, atol=1e-12):
        raise ValueError(f"{name} must be symmetric, got {_describe(array)}")
    eigenvalues = np.linalg.eigvalsh(array)
    floor = -1e-12 * max(1.0, float(np.max(np.abs(eigenvalues))))
    if (allow_semidefinite and eigenvalues.min() < floor) or (
        not allow_semidefinite and eigenvalues.min() <= 0.0
    ):
        kind = "positive semidefinite" if allow_semidefinite else "positive definite"
        raise ValueError(f"{name} must be {kind}, its eigenvalues are {_describe(eigenvalues)}")
    return np.ascontiguousarray(0.5 * (array + array.T))


ChoiceT = TypeVar("ChoiceT", bound=StrEnum)


def parse_choice(kind: type[ChoiceT], what: str, name: str) -> ChoiceT:
    """The member of the string enum ``kind`` named ``name``; ValueError listing the choices."""
    try:
        return kind(name)
    except ValueError:
        choices = ", ".join(m.value for m in kind)
        raise ValueError(f"{what} must be one of {choices}, got {name!r}") from None
