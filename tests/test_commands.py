"""The bridge's command book (ROS-free): what it takes, clips, refuses, and how it counts."""

from __future__ import annotations

import numpy as np
import pytest

from mic_sim_bridge.commands import CommandBook, CommandRejected

LEFT = ["left_j1", "left_j2", "left_j3"]
RIGHT = ["right_j1", "right_j2"]


def book() -> CommandBook:
    return CommandBook.create(
        [
            ("left", LEFT, np.array([10.0, 10.0, 0.0])),  # the third joint is not limited
            ("right", RIGHT, np.array([5.0, 5.0])),
        ]
    )


def test_a_stamped_command_in_any_joint_order_lands_in_each_arms_order() -> None:
    b = book()
    names = ["right_j2", "left_j3", "left_j1", "right_j1", "left_j2"]
    assert b.take_stamped(names, [2.0, 300.0, 1.0, -1.0, 3.0], 7.0, 1_000_000) is None
    left, right = b.efforts()
    np.testing.assert_array_equal(left, [1.0, 3.0, 300.0])  # 300 on the unlimited joint stays
    np.testing.assert_array_equal(right, [-1.0, 2.0])
    assert b.complete_for(1_000_000) and not b.complete_for(2_000_000)
    assert (b.accepted, b.clipped, b.rejected) == (1, 0, 0)
    # The same names again (the cached layout) with other values.
    b.take_stamped(names, [0.5, 0.0, 0.0, 0.0, 0.0], 8.0, 2_000_000)
    np.testing.assert_array_equal(b.efforts()[1], [0.0, 0.5])
    assert b.complete_for(2_000_000) and b.accepted == 2


def test_efforts_beyond_the_limits_are_clipped_and_counted_once_per_command() -> None:
    b = book()
    warning = b.take_stamped(LEFT + RIGHT, [11.0, -20.0, 50.0, 6.0, -1.0], 1.0, 0)
    assert warning is not None and "clipped" in warning and "left" in warning
    left, right = b.efforts()
    np.testing.assert_array_equal(left, [10.0, -10.0, 50.0])
    np.testing.assert_array_equal(right, [5.0, -1.0])
    assert (b.accepted, b.clipped) == (1, 1)


@pytest.mark.parametrize(
    ("names", "values", "cause", "words"),
    [
        (LEFT + RIGHT, [0.0] * 4, "wrong_length", "4 efforts for 5 joint names"),
        ([*LEFT, "ghost"], [0.0] * 4, "unknown_joint", "['ghost']"),
        (
            LEFT + RIGHT[:1],
            [0.0] * 4,
            "wrong_length",
            "arm right: effort command lacks ['right_j2']",
        ),
        (LEFT + RIGHT, [0.0, np.nan, 0.0, 0.0, 0.0], "non_finite", "left_j2"),
        (LEFT + RIGHT, [0.0, 0.0, 0.0, 0.0, np.inf], "non_finite", "right_j2"),
        (LEFT + RIGHT, [1e308, 1e308, 0.0, 0.0, 0.0], None, None),  # finite, clipped
    ],
)
def test_a_bad_stamped_command_is_refused_whole_naming_the_cause(
    names: list[str], values: list[float], cause: str | None, words: str | None
) -> None:
    b = book()
    b.take_stamped(LEFT + RIGHT, [1.0] * 5, 1.0, 5)
    if cause is None:
        b.take_stamped(names, values, 2.0, 6)
        np.testing.assert_array_equal(b.efforts()[0], [10.0, 10.0, 0.0])
        return
    with pytest.raises(CommandRejected) as info:
        b.take_stamped(names, values, 2.0, 6)
    assert info.value.cause == cause and str(words) in str(info.value)
    # Nothing of it was kept: not even the arms it got right.
    assert all(np.array_equal(e, np.ones_like(e)) for e in b.efforts())
    assert b.complete_for(5) and (b.accepted, b.rejected) == (1, 1)


def test_a_command_for_one_arm_leaves_the_other_arms_command_alone() -> None:
    b = book()
    b.take_stamped(LEFT + RIGHT, [1.0] * 5, 1.0, 5)
    b.take_stamped(RIGHT, [2.0, 2.0], 2.0, 6)
    np.testing.assert_array_equal(b.efforts()[0], [1.0, 1.0, 1.0])
    assert not b.complete_for(6)  # left still answers tick 5
    assert b.newest_wall() == 1.0


def test_per_arm_commands_are_validated_like_stamped_ones() -> None:
    b = book()
    assert b.take_arm("right", [1.0, 2.0], 3.0) is None
    assert "clipped" in (b.take_arm("right", [9.0, 2.0], 4.0) or "")
    for arm, data, cause in (
        ("middle", [0.0], "unknown_arm"),
        ("right", [0.0], "wrong_length"),
        ("left", [0.0, np.nan, 0.0], "non_finite"),
    ):
        with pytest.raises(CommandRejected) as info:
            b.take_arm(arm, data, 5.0)
        assert info.value.cause == cause
    np.testing.assert_array_equal(b.efforts()[1], [5.0, 2.0])
    assert (b.accepted, b.clipped, b.rejected) == (2, 1, 3)
    assert b.all_received_since(4.0) is False  # left never got one
