"""Commands off the wire into the bridge's :class:`~mic_sim_bridge.commands.CommandBook`, ROS-free.

The node hands each message to :class:`CommandIntake` as it arrives (a per-arm
Float64MultiArray, a mic_msgs/EffortCommand deserialized or read in place, or one that did not
deserialize); the intake counts it, has the book check and keep it, logs a refusal or a clip at
most once a second per cause, and measures the sensor-to-command time: from the first sensor
message of a tick leaving (:meth:`CommandIntake.sensors_sent`) to the bridge taking the last
command that answers it. Tick 0, which waits for the controller to start, is not counted.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mic_controller.rules.log import Log
from mic_sim_bridge.commands import CommandBook, CommandRejected
from mic_sim_bridge.timing import DurationHistogram

SENT_TICKS = 256  # ticks whose send time is kept, for the sensor-to-command time of late answers
THROTTLE_S = 1.0  # a cause is logged at most this often [s, wall]


class CommandIntake:
    """The bridge's command intake: ``book`` keeps the commands, ``log`` hears of refusals."""

    def __init__(
        self,
        book: CommandBook,
        period_ns: int,
        log: Log,
        wall: Callable[[], float] = time.monotonic,
        perf: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.book = book
        self.period_ns = period_ns
        self.log = log
        self._wall, self._perf = wall, perf
        self.seen = 0  # command messages taken off the wire (real time drains them)
        self.stamped_seen = False  # a good stamped command came: lockstep follows the stamps
        self.sensor_to_command = DurationHistogram()  # [s, wall]
        self._names: list[str] = []  # of the last good stamped command: the layout read in place
        self._last_logged: dict[str, float] = {}
        # When the sensors of the last SENT_TICKS ticks started to go out [s, perf_counter], by
        # tick % SENT_TICKS (real time answers a tick after the bridge has gone on).
        self._sent_tick = np.full(SENT_TICKS, -1, dtype=np.int64)
        self._sent_at = np.zeros(SENT_TICKS)
        self._answered_tick = -1  # the newest tick whose answer was counted

    # ----------------------------------------------------------------- the wire
    def arm_callback(self, arm: str) -> Callable[[Any], None]:
        """The callback of ``arm``'s Float64MultiArray subscription."""

        def callback(msg: Any) -> None:
            self.seen += 1
            try:
                warning = self.book.take_arm(arm, msg.data, self._wall())
            except CommandRejected as exc:
                self._throttled(exc.cause, str(exc))
                return
            if warning:
                self._throttled("clipped", warning, rejected=False)

        return callback

    def take_message(self, msg: Any) -> bool:
        """A deserialized EffortCommand; whether it was taken (its names are then the layout
        :meth:`take_image` reads in place)."""
        self.seen += 1
        if not msg.joint_names:
            self.book.rejected += 1
            self._throttled("empty", "effort command names no joints")
            return False
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        names = list(msg.joint_names)
        if not self._take_stamped(names, msg.effort, stamp_ns):
            return False
        self._names = names
        return True

    def take_image(self, image: Any) -> None:
        """An EffortCommand read in place (a WireImage of the layout last taken)."""
        self.seen += 1
        self._take_stamped(self._names, image.field("effort").copy(), image.stamp().get_ns())

    def undecodable(self, exc: Exception) -> None:
        self.seen += 1
        self.book.rejected += 1
        self._throttled("undecodable", f"undecodable effort command ({type(exc).__name__})")

    # ----------------------------------------------------------------- the loops' questions
    def answered(self, stamp_ns: int, sent_wall: float) -> bool:
        """The commands answer the tick at ``stamp_ns`` whose sensors went out at
        ``sent_wall``: once stamped commands came, every arm's stamp is the tick's; until
        then, every arm got a command since."""
        if self.stamped_seen:
            return self.book.complete_for(stamp_ns)
        return self.book.all_received_since(sent_wall)

    def sensors_sent(self, tick: int) -> None:
        """The sensors of ``tick`` go out now (a re-sent tick counts from its first sending)."""
        slot = tick % SENT_TICKS
        if self._sent_tick[slot] != tick:
            self._sent_tick[slot], self._sent_at[slot] = tick, self._perf()

    # ----------------------------------------------------------------- inside
    def _take_stamped(self, names: Sequence[str], effort: Any, stamp_ns: int) -> bool:
        book = self.book
        try:
            warning = book.take_stamped(names, effort, self._wall(), stamp_ns)
        except CommandRejected as exc:
            self._throttled(exc.cause, str(exc))
            return False
        self.stamped_seen = True
        tick = stamp_ns // self.period_ns
        slot = tick % SENT_TICKS
        if (
            tick > max(self._answered_tick, 0)  # tick 0 is the start-up handshake: not counted
            and self._sent_tick[slot] == tick
            and stamp_ns == tick * self.period_ns
            and book.complete_for(stamp_ns)
        ):
            self._answered_tick = tick
            self.sensor_to_command.add(self._perf() - float(self._sent_at[slot]))
        if warning:
            self._throttled("clipped", warning, rejected=False)
        return True

    def _throttled(self, cause: str, message: str, rejected: bool = True) -> None:
        """Log at most once a second per cause: an error for a rejected command, else a warning."""
        now = self._wall()
        if now - self._last_logged.get(cause, -1e9) < THROTTLE_S:
            return
        self._last_logged[cause] = now
        if rejected:
            self.log.error(f"command rejected ({cause}): {message}; holding the last good command")
        else:
            self.log.warning(message)
