"""Argument checks: what they accept, what they refuse, and the message naming the argument."""

from __future__ import annotations

import numpy as np
import pytest

from mic_controller.core.validation import all_finite, as_finite_array


def test_a_float64_array_of_the_right_shape_is_returned_as_it_is() -> None:
    for value, shape in ((np.arange(3.0), (3,)), (np.eye(3), (3, 3)), (np.eye(3).T, (3, 3))):
        assert as_finite_array("x", value, shape) is value


@pytest.mark.parametrize(
    ("value", "shape"),
    [
        (np.array([1e200, -1e200, 3.0]), (3,)),  # x.x overflows: the full check accepts it
        (np.full((3, 3), 1e160), (3, 3)),
        ([1.0, 2.0, 3.0], (3,)),
        (np.array([1, 2, 3]), (3,)),
        (np.arange(3.0, dtype=np.float32), (3,)),
        (np.zeros((4, 3)), (-1, 3)),
        (np.zeros(0), (0,)),
    ],
)
def test_finite_values_are_accepted_whatever_their_form(
    value: object, shape: tuple[int, ...]
) -> None:
    out = as_finite_array("x", value, shape)  # type: ignore[arg-type]
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, np.asarray(value, dtype=np.float64))


@pytest.mark.parametrize(
    ("value", "shape", "message"),
    [
        (np.array([0.0, np.nan, 1.0]), (3,), r"x must be finite, got \[ ?0\. +nan +1\.\]"),
        (np.array([np.inf, 0.0, 1.0]), (3,), "x must be finite"),
        (np.diag([1.0, -np.inf, 1.0]), (3, 3), "x must be finite"),
        (np.array([1e200, np.nan, 0.0]), (3,), "x must be finite"),
        (np.zeros(4), (3,), r"x must have shape \(3,\), got shape \(4,\)"),
        (np.zeros(9), (3, 3), r"x must have shape \(3, 3\), got shape \(9,\)"),
        ("abc", (3,), "x must be numeric, got 'abc'"),
    ],
)
def test_non_finite_or_malformed_values_are_refused_naming_the_argument(
    value: object, shape: tuple[int, ...], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        as_finite_array("x", value, shape)  # type: ignore[arg-type]


def test_all_finite_checks_entry_by_entry_where_the_sum_overflows() -> None:
    assert all_finite(np.array([1e308, 1e308]))  # the sum is inf, every entry is finite
    assert not all_finite(np.array([1.0, np.nan]))
    assert not all_finite(np.array([1e308, np.inf]))
    assert all_finite(np.zeros(3))
