"""When mic_node ticks, and when it stops commanding.

``tick_source``:

- ``sensors`` (lockstep): a tick per new sensor stamp, as soon as every input has delivered
  its sample of that stamp (or had it refused), or at once when an input is more than the
  sensor timeout behind (then it is stale and the tick sends the safe output);
- ``timer``: at the control rate on the newest samples; the first tick (and the first after a
  restarted sensor stream) runs on the first complete sample, since a bridge that starts its
  clock at the first command would otherwise never move the timer's clock.

``wait_for_subscriber``: no tick runs until the awaited node listens to the outputs; then the
gate stays open. Joint states silent for ``sensor_timeout_wall_s`` of wall time: stop
commanding (the bridge's watchdog holds the arms) until they return.
"""

from __future__ import annotations

from collections.abc import Callable

from mic_controller.rules.samples import SampleStore


class TickGate:
    """The tick's timing state: the last tick's stamp, the subscriber gate, commanding."""

    def __init__(self, tick_source: str, wait_for_subscriber: bool) -> None:
        self.tick_source = tick_source
        self.last_tick_ns = -1
        self.open = not wait_for_subscriber
        self.commanding = True

    def ticks_on_samples(self) -> bool:
        """Whether a new sample may start a tick: always with ``sensors``; with ``timer``
        only until the first tick."""
        return self.tick_source == "sensors" or self.last_tick_ns < 0

    def due(
        self, stamp_ns: int, store: SampleStore, timeout_ns: int, listening: Callable[[], bool]
    ) -> bool:
        """A tick at the newest joint stamp ``stamp_ns`` is due: it is new, the gate is open
        (``listening`` is asked while it is shut, and opens it), and every input holds its
        sample of that stamp, or one is too far behind to wait for."""
        if stamp_ns <= self.last_tick_ns:
            return False
        if not self.open:
            if not listening():
                return False
            self.open = True
        return store.complete(stamp_ns) or store.behind(stamp_ns, timeout_ns)

    def due_on_timer(self, stamp_ns: int) -> bool:
        """A timer tick is due on a joint stamp newer than the last tick's, the gate open."""
        return stamp_ns > self.last_tick_ns and self.open

    def went_silent(self, silent_s: float, timeout_s: float) -> bool:
        """Joint states have been silent for ``silent_s`` [s, wall]: True when this stops the
        commanding (once, until :meth:`resume`)."""
        if silent_s > timeout_s and self.commanding:
            self.commanding = False
            return True
        return False

    def resume(self) -> bool:
        """A tick runs: True when it resumes commanding after a silence."""
        if self.commanding:
            return False
        self.commanding = True
        return True
