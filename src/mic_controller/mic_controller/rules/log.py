"""What the rules report, through the node's logger (or a test's list)."""

from __future__ import annotations

from typing import Any, Protocol


class Log(Protocol):
    """The calls of rclpy's logger the rules make; ``throttle_duration_sec`` [s] with error."""

    def info(self, message: str, **kwargs: Any) -> Any: ...

    def warning(self, message: str, **kwargs: Any) -> Any: ...

    def error(self, message: str, **kwargs: Any) -> Any: ...


class Once:
    """Causes already reported: each is logged once until it is cleared."""

    def __init__(self, log: Log) -> None:
        self.log = log
        self.causes: set[str] = set()

    def warning(self, cause: str, message: str) -> None:
        if cause not in self.causes:
            self.causes.add(cause)
            self.log.warning(message)

    def info(self, cause: str, message: str) -> None:
        if cause not in self.causes:
            self.causes.add(cause)
            self.log.info(message)

    def clear(self, prefix: str) -> list[str]:
        """Forget the causes that start with ``prefix``; returns them, prefix removed, in
        the order they were reported."""
        cleared = [c for c in self.causes if c.startswith(prefix)]
        for cause in cleared:
            self.causes.discard(cause)
        return [c[len(prefix) :] for c in cleared]
