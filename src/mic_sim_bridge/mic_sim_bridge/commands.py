"""Effort commands as the bridge takes them: validated, clipped, held; and the watchdog.

ROS-free: the node hands over plain arrays and names, this module decides.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mic_controller.core.validation import all_finite


class CommandRejected(ValueError):  # noqa: N818 - a verdict, not a crash
    """A command that is refused as a whole; the message names the cause."""

    def __init__(self, cause: str, message: str) -> None:
        super().__init__(message)
        self.cause = cause


@dataclass
class ArmCommands:
    """The latest accepted command of one arm, and since when (wall clock [s])."""

    name: str
    joints: list[str]
    limits: np.ndarray  # [N m or N] per joint; <= 0: not limited
    effort: np.ndarray
    received_wall: float = -1.0
    stamp_ns: int = -1  # sim time [ns] the command answers (-1: unstamped)
    bound: np.ndarray = field(init=False)  # |effort| bound per joint (inf where not limited)

    def __post_init__(self) -> None:
        self.bound = np.where(self.limits > 0.0, self.limits, np.inf)


@dataclass
class CommandBook:
    """Validates incoming efforts and keeps the last good one per arm."""

    arms: list[ArmCommands]
    accepted: int = 0
    clipped: int = 0
    rejected: int = 0
    _by_joint: dict[str, tuple[int, int]] = field(default_factory=dict)
    # joint names of a stamped command -> (arm, positions of its joints in the command)
    _layouts: dict[tuple[str, ...], list[tuple[int, np.ndarray]]] = field(default_factory=dict)

    @classmethod
    def create(cls, arms: Sequence[tuple[str, Sequence[str], np.ndarray]]) -> CommandBook:
        """``arms``: (arm name, prefixed joint names in command order, effort limits)."""
        book = cls(
            [
                ArmCommands(n, list(j), np.asarray(lim, float), np.zeros(len(j)))
                for n, j, lim in arms
            ]
        )
        for a, arm in enumerate(book.arms):
            for k, joint in enumerate(arm.joints):
                book._by_joint[joint] = (a, k)
        return book

    def index(self, arm: str) -> int:
        for i, a in enumerate(self.arms):
            if a.name == arm:
                return i
        raise CommandRejected("unknown_arm", f"command for unknown arm {arm!r}")

    def _validated(self, arm: ArmCommands, effort: np.ndarray) -> tuple[np.ndarray, bool]:
        """(the effort to apply, whether it was clipped to the limits); raises CommandRejected."""
        if effort.shape != (len(arm.joints),):
            raise CommandRejected(
                "wrong_length",
                f"arm {arm.name}: command has {effort.size} efforts, expected {len(arm.joints)}",
            )
        if not all_finite(effort):
            bad = [arm.joints[i] for i in np.flatnonzero(~np.isfinite(effort))]
            raise CommandRejected(
                "non_finite", f"arm {arm.name}: non-finite effort for {', '.join(bad)}"
            )
        if (np.abs(effort) > arm.bound).any():
            return np.clip(effort, -arm.bound, arm.bound), True
        return effort, False

    def _store(
        self, taken: list[tuple[int, np.ndarray, bool]], now_wall: float, stamp_ns: int
    ) -> str | None:
        """Keep validated efforts (arm index, effort, clipped) as one accepted command."""
        self.accepted += 1
        clipped = [self.arms[a] for a, _, was_clipped in taken if was_clipped]
        for a, value, _ in taken:
            arm = self.arms[a]
            arm.effort = value
            arm.received_wall = now_wall
            arm.stamp_ns = stamp_ns
        if clipped:
            self.clipped += 1
            arm = clipped[0]
            return f"arm {arm.name}: efforts beyond the limits {arm.limits.tolist()} were clipped"
        return None

    def take_arm(self, arm: str, data: Sequence[float], now_wall: float) -> str | None:
        """A per-arm Float64MultiArray. Returns a warning (clipped) or None; raises CommandRejected."""
        try:
            index = self.index(arm)
            value, was_clipped = self._validated(
                self.arms[index], np.asarray(data, dtype=np.float64)
            )
        except CommandRejected:
            self.rejected += 1
            raise
        return self._store([(index, value, was_clipped)], now_wall, -1)

    def _layout(self, joint_names: Sequence[str]) -> list[tuple[int, np.ndarray]]:
        """Per arm a command names: (arm index, where its joints sit in the command, in the
        arm's order). Every arm named must be named whole. Checked once per set of names."""
        key = tuple(joint_names)
        layout = self._layouts.get(key)
        if layout is not None:
            return layout
        unknown = [n for n in key if n not in self._by_joint]
        if unknown:
            raise CommandRejected("unknown_joint", f"effort command names unknown joints {unknown}")
        position = {name: i for i, name in enumerate(key)}  # a repeated name: the last counts
        layout = []
        for a in dict.fromkeys(self._by_joint[n][0] for n in key):  # arms in order of mention
            arm = self.arms[a]
            missing = [j for j in arm.joints if j not in position]
            if missing:
                raise CommandRejected(
                    "wrong_length", f"arm {arm.name}: effort command lacks {missing}"
                )
            layout.append((a, np.array([position[j] for j in arm.joints], dtype=np.intp)))
        if len(self._layouts) < 16:  # a publisher that varies its names is served, not cached
            self._layouts[key] = layout
        return layout

    def take_stamped(
        self, joint_names: Sequence[str], effort: Sequence[float], now_wall: float, stamp_ns: int
    ) -> str | None:
        """A mic_msgs/EffortCommand for several arms at once, by joint name: taken whole or
        refused whole. Returns a warning (clipped) or None; raises CommandRejected."""
        try:
            values = np.asarray(effort, dtype=np.float64)
            if values.shape != (len(joint_names),):
                raise CommandRejected(
                    "wrong_length",
                    f"effort command has {values.size} efforts for {len(joint_names)} joint names",
                )
            taken = [
                (a, *self._validated(self.arms[a], values[where]))
                for a, where in self._layout(joint_names)
            ]
        except CommandRejected:
            self.rejected += 1
            raise
        return self._store(taken, now_wall, stamp_ns)

    def complete_for(self, stamp_ns: int) -> bool:
        """Every arm has a stamped command answering sim time ``stamp_ns``."""
        return all(a.stamp_ns == stamp_ns for a in self.arms)

    def all_received_since(self, wall: float) -> bool:
        return all(a.received_wall >= wall for a in self.arms)

    def newest_wall(self) -> float:
        return min(a.received_wall for a in self.arms)

    def efforts(self) -> list[np.ndarray]:
        return [a.effort.copy() for a in self.arms]


@dataclass
class Watchdog:
    """Engages when no complete command came for ``timeout_s`` of wall time; releases on the next one."""

    timeout_s: float
    active: bool = False
    engagements: int = 0

    def update(self, now_wall: float, last_command_wall: float) -> str | None:
        """Returns "engaged" or "released" on a change, else None."""
        stale = last_command_wall < 0.0 or now_wall - last_command_wall > self.timeout_s
        if stale and not self.active:
            self.active = True
            self.engagements += 1
            return "engaged"
        if not stale and self.active:
            self.active = False
            return "released"
        return None
