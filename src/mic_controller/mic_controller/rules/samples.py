"""The newest sample of each input of the controller, and which of them a tick may use.

Sensor time is each sample's header stamp [ns]; wall time is ``time.monotonic`` [s] at its
arrival. A refused sample is not held, but its stamp counts as arrived (``refused_stamp_ns``):
a lockstep tick then need not wait for a sample that will never come, and runs with that
input stale.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Latest:
    """The newest accepted sample of one input."""

    stamp_ns: int = -1
    received_wall: float = -1.0
    refused_stamp_ns: int = -1  # the newest stamp whose sample was refused (arrived, stale)
    value: Any = None


@dataclass
class Counters:
    """What the node counted since it started."""

    ticks: int = 0
    refused: dict[str, int] = field(default_factory=dict)
    stale_ticks: int = 0
    out_of_order: int = 0  # samples older than the one held, dropped

    def refuse(self, topic: str) -> None:
        self.refused[topic] = self.refused.get(topic, 0) + 1


class SampleStore:
    """The newest sample of each input, by topic, in the order given; ``optional`` inputs are
    held when they come but no tick waits for them nor is stale without them."""

    def __init__(self, inputs: Iterable[str], optional: Iterable[str] = ()) -> None:
        self.latest: dict[str, Latest] = {topic: Latest() for topic in inputs}
        for topic in optional:
            self.latest.setdefault(topic, Latest())
        skip = set(optional)
        self.required = {t: s for t, s in self.latest.items() if t not in skip}

    def __getitem__(self, topic: str) -> Latest:
        return self.latest[topic]

    def __contains__(self, topic: object) -> bool:
        return topic in self.latest

    def complete(self, stamp_ns: int) -> bool:
        """Every input has delivered (or had refused) its sample of ``stamp_ns``."""
        return all(stamp_ns in (s.stamp_ns, s.refused_stamp_ns) for s in self.required.values())

    def behind(self, stamp_ns: int, timeout_ns: int) -> bool:
        """Some input's newest sample is more than ``timeout_ns`` older than ``stamp_ns``."""
        return any(stamp_ns - s.stamp_ns > timeout_ns for s in self.required.values())

    def stale(self, stamp_ns: int, timeout_ns: int) -> list[str]:
        """The inputs a tick at ``stamp_ns`` may not use: never received, older than
        ``timeout_ns``, or refused at that very stamp (and not received at it)."""
        return [
            topic
            for topic, s in self.required.items()
            if s.value is None
            or stamp_ns - s.stamp_ns > timeout_ns
            or (s.refused_stamp_ns == stamp_ns and s.stamp_ns != stamp_ns)
        ]

    def forget(self) -> None:
        """Drop every sample (a restarted sensor stream)."""
        for s in self.latest.values():
            s.stamp_ns = s.refused_stamp_ns = -1
            s.value = None
