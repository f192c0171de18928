"""Effort commands as the bridge takes them: validated, clipped, held; and the watchdog.

ROS-free: the node hands over plain arrays and names, this module decides.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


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
    limits: np.ndarray
    effort: np.ndarray
    received_wall: float = -1.0
    stamp_ns: int = -1  # sim time [ns] the command answers (-1: unstamped)


@dataclass
class CommandBook:
    """Validates incoming efforts and keeps the last good one per arm."""

    arms: list[ArmCommands]
    accepted: int = 0
    clipped: int = 0
    rejected: int = 0
    _by_joint: dict[str, tuple[int, int]] = field(default_factory=dict)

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
        if effort.shape != (len(arm.joints),):
            raise CommandRejected(
                "wrong_length",
                f"arm {arm.name}: command has {effort.size} efforts, expected {len(arm.joints)}",
            )
        if not np.all(np.isfinite(effort)):
            bad = [arm.joints[i] for i in np.flatnonzero(~np.isfinite(effort))]
            raise CommandRejected(
                "non_finite", f"arm {arm.name}: non-finite effort for {', '.join(bad)}"
            )
        limited = arm.limits > 0.0
        over = limited & (np.abs(effort) > arm.limits)
        if np.any(over):
            return np.where(limited, np.clip(effort, -arm.limits, arm.limits), effort), True
        return effort, False

    def _store(self, index: int, effort: np.ndarray, now_wall: float, stamp_ns: int) -> str | None:
        arm = self.arms[index]
        value, was_clipped = self._validated(arm, effort)
        arm.effort = value
        arm.received_wall = now_wall
        arm.stamp_ns = stamp_ns
        self.accepted += 1
        if was_clipped:
            self.clipped += 1
            return f"arm {arm.name}: efforts beyond the limits {arm.limits.tolist()} were clipped"
        return None

    def take_arm(self, arm: str, data: Sequence[float], now_wall: float) -> str | None:
        """A per-arm Float64MultiArray. Returns a warning (clipped) or None; raises CommandRejected."""
        try:
            index = self.index(arm)
            return self._store(index, np.asarray(data, dtype=np.float64), now_wall, -1)
        except CommandRejected:
            self.rejected += 1
            raise

    def take_stamped(
        self, joint_names: Sequence[str], effort: Sequence[float], now_wall: float, stamp_ns: int
    ) -> str | None:
        """A mic_msgs/EffortCommand for several arms at once, by joint name."""
        try:
            values = np.asarray(effort, dtype=np.float64)
            if values.shape != (len(joint_names),):
                raise CommandRejected(
                    "wrong_length",
                    f"effort command has {values.size} efforts for {len(joint_names)} joint names",
                )
            unknown = [n for n in joint_names if n not in self._by_joint]
            if unknown:
                raise CommandRejected(
                    "unknown_joint", f"effort command names unknown joints {unknown}"
                )
            per_arm: dict[int, np.ndarray] = {}
            for name, value in zip(joint_names, values, strict=True):
                a, k = self._by_joint[name]
                per_arm.setdefault(a, np.full(len(self.arms[a].joints), np.nan))[k] = value
            for a, arm_effort in per_arm.items():
                missing = [self.arms[a].joints[k] for k in np.flatnonzero(np.isnan(arm_effort))]
                if missing and np.all(np.isfinite(values)):
                    raise CommandRejected(
                        "wrong_length", f"arm {self.arms[a].name}: effort command lacks {missing}"
                    )
            for a, arm_effort in per_arm.items():  # all validated before any is stored
                self._validated(self.arms[a], arm_effort)
        except CommandRejected:
            self.rejected += 1
            raise
        warnings = [self._store(a, e, now_wall, stamp_ns) for a, e in per_arm.items()]
        self.accepted -= len(per_arm) - 1  # one command message
        return next((w for w in warnings if w), None)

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
