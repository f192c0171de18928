"""The bridge's two loops, ROS-free: they drive a :class:`Bridge` (the node) tick by tick.

lockstep  After publishing tick k's sensors the bridge waits for the commands that answer
          them (an EffortCommand stamped with tick k's time, or one Float64MultiArray per arm
          received after the sensors went out), then steps. Runs are deterministic and as fast
          as the loop allows. Before the first command the world waits (and re-publishes).
realtime  Steps on the wall clock at the control rate with the latest commands held, and
          measures its tick jitter. A tick that starts late first takes every command
          already received. With ``start_after_command`` (mic_run sets it) the wall clock
          starts at the first command, tick 0 re-sent meanwhile.

In both, when commands stop for longer than the watchdog's timeout (wall clock; in lockstep
its ``lockstep_timeout_s``, 2 s by default: there the world waits, and a stall of the machine
must not change a deterministic run) the arms are held and a warning says so; control resumes
when commands return. With ``start_after_subscriber`` no sensor goes out before that node
listens to the sensor topics.

The loops take the wall clock (``clock``, [s, monotonic]) and the run's end (``stop`` set by a
signal, ``ok`` false once ROS shut down) as arguments, so that a test drives them with a clock
of its own and no DDS.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from mic_controller.rules.log import Log
from mic_sim_bridge.commands import CommandBook, Watchdog
from mic_sim_bridge.rules.bridge_config import BridgeConfig
from mic_sim_bridge.rules.command_intake import CommandIntake
from mic_sim_bridge.rules.run_timing import RunTiming

# Before the first command (lockstep; real time with start_after_command): re-send tick 0 this
# often.
REPUBLISH_PERIOD_S = 0.5
START_PATIENCE_S = 5.0  # start_after_subscriber, start_after_command: warn once after this long
DRAIN_LIMIT = 64  # a late real-time tick spins at most this often for commands already received


class Stop(Protocol):
    """Set when the run is to end (SIGINT, SIGTERM)."""

    requested: bool


class Bridge(Protocol):
    """What the loops drive: the node's state and operations."""

    config: BridgeConfig
    period_ns: int
    commands: CommandBook
    intake: CommandIntake
    watchdog: Watchdog
    timing: RunTiming
    published_wall: float  # when this tick's sensors last went out [s, monotonic]

    @property
    def finished(self) -> bool:
        """The run's ticks are done."""

    def now_ns(self) -> int:
        """The tick's sim time [ns]."""

    def get_logger(self) -> Log: ...

    def spin_once(self, timeout_s: float) -> None:
        """Handle what arrives within ``timeout_s`` (one executor spin)."""

    def wait_once(self, timeout_s: float) -> None:
        """Wait for commands, at most ``timeout_s``, the bridge's way (``wait``)."""

    def take_commands(self) -> int:
        """Take the commands waiting on the wire now, without the executor; how many."""

    def listens(self) -> bool:
        """The ``start_after_subscriber`` node listens to every sensor topic."""

    def publish_sensors(self) -> None:
        """Publish this tick's sensors (the same bytes again for a tick already sent)."""

    def publish_separate(self) -> None:
        """Publish this tick's separate sensor topics and /clock, unless they went out."""

    def publish_status(self) -> None: ...

    def step(self, efforts: list[np.ndarray] | None) -> None:
        """One control period with ``efforts``, or with the watchdog's hold when None."""

    def report_watchdog(self, change: str | None) -> None:
        """Log a change of the watchdog ("engaged", "released")."""


def wait_for_start_subscriber(
    bridge: Bridge, stop: Stop, ok: Callable[[], bool], clock: Callable[[], float]
) -> None:
    """With ``start_after_subscriber``, until that node subscribes to the sensor topics (and
    each publisher has matched it): no sensor message goes out before, so a recorder started
    beside the controller misses no tick."""
    name = bridge.config.start_after_subscriber
    if not name:
        return
    waiting_since = clock()
    warned = False
    while not stop.requested and ok() and not bridge.listens():
        bridge.spin_once(0.05)
        if not warned and clock() - waiting_since > START_PATIENCE_S:
            warned = True
            bridge.get_logger().warning(
                f"not stepping yet: waiting for node '{name}' to subscribe to the sensor "
                "topics (parameter start_after_subscriber)"
            )
    if not stop.requested:
        bridge.get_logger().info(f"{name} subscribes to the sensor topics: stepping")


def resend_tick_when_due(bridge: Bridge, now: float) -> bool:
    """Before the first command: publish the tick's sensors and status again once
    REPUBLISH_PERIOD_S has passed since they last went out (the controller may not have
    discovered the bridge yet). True if they went out."""
    if now - bridge.published_wall <= REPUBLISH_PERIOD_S:
        return False
    bridge.publish_sensors()
    bridge.publish_status()
    return True


def run_lockstep(
    bridge: Bridge, stop: Stop, ok: Callable[[], bool], clock: Callable[[], float] = time.monotonic
) -> None:
    """Publish, wait for the answering commands (or the watchdog), step; until the duration ends."""
    wait_for_start_subscriber(bridge, stop, ok, clock)
    commands, intake, watchdog = bridge.commands, bridge.intake, bridge.watchdog
    separate_after_command = bridge.config.separate_after_command
    period_s = bridge.period_ns * 1e-9
    started = False
    bridge.publish_sensors()
    bridge.publish_status()
    while not stop.requested and ok() and not bridge.finished:
        sent = bridge.published_wall
        stamp = bridge.now_ns()
        while not stop.requested:
            bridge.wait_once(0.005)
            if intake.answered(stamp, sent):
                break
            now = clock()
            if not started and resend_tick_when_due(bridge, now):
                sent = min(sent, bridge.published_wall)
            # Commands overdue: the watchdog takes over; while it holds, step at the control rate.
            patience = period_s if watchdog.active else watchdog.timeout_s
            if started and now - sent > patience:
                break
        if stop.requested:
            break
        now = clock()
        answered = intake.answered(stamp, sent)
        if answered and not started:
            started, bridge.timing.first_step_wall = True, now
        bridge.report_watchdog(watchdog.update(now, now if answered else commands.newest_wall()))
        if separate_after_command:
            bridge.publish_separate()  # this tick's, before the world moves on
        bridge.step(commands.efforts() if answered else None)
        bridge.publish_sensors()
    if separate_after_command:
        bridge.publish_separate()  # the last tick's: the recording ends with it


def drain_commands(bridge: Bridge) -> None:
    """Take every command already received, before a late real-time step: without it a bridge
    that runs late never spins and acts on ever older commands (it did: 12-75 ms behind).
    (An idle ``spin_once(0)`` of this rclpy's EventsExecutor costs ~90 us: on time, the wait
    for the tick does the taking.) With wait:=poll the commands are taken directly."""
    if bridge.config.polling:
        bridge.take_commands()
        return
    intake = bridge.intake
    for _ in range(DRAIN_LIMIT):
        seen = intake.seen
        bridge.spin_once(0.0)
        if intake.seen == seen:
            return


def wait_for_first_command(
    bridge: Bridge, stop: Stop, ok: Callable[[], bool], clock: Callable[[], float]
) -> None:
    """Real time with ``start_after_command``: re-send tick 0 every REPUBLISH_PERIOD_S until a
    command comes (the controller may not have discovered the bridge yet, or still be starting
    up). It is taken: the first step applies it."""
    intake = bridge.intake
    waiting_since = clock()
    warned = False
    while not stop.requested and ok() and intake.seen == 0:
        bridge.wait_once(0.005)
        now = clock()
        resend_tick_when_due(bridge, now)
        if not warned and now - waiting_since > START_PATIENCE_S:
            warned = True
            bridge.get_logger().warning(
                "real time not started yet: waiting for a first command (parameter "
                "start_after_command)"
            )
    if intake.seen and not stop.requested:
        bridge.get_logger().info(
            f"first command after {clock() - waiting_since:.2f} s: real time starts"
        )


def run_realtime(
    bridge: Bridge, stop: Stop, ok: Callable[[], bool], clock: Callable[[], float] = time.monotonic
) -> None:
    """Step on the wall clock at the control rate with the latest commands held."""
    period = bridge.period_ns * 1e-9
    commands, watchdog, timing = bridge.commands, bridge.watchdog, bridge.timing
    wait_once, step, publish_sensors = bridge.wait_once, bridge.step, bridge.publish_sensors
    add_start, periods = timing.tick_timing.add_start, timing.periods
    wait_for_start_subscriber(bridge, stop, ok, clock)
    publish_sensors()
    bridge.publish_status()
    if bridge.config.start_after_command:
        wait_for_first_command(bridge, stop, ok, clock)
    next_tick = clock()
    last_start = None
    while not stop.requested and ok() and not bridge.finished:
        next_tick += period
        waited = False
        while True:
            remaining = next_tick - clock()
            if remaining <= 0.0:
                break
            wait_once(min(remaining, 0.002) if remaining > 2e-4 else 0.0)
            waited = True
        if not waited:  # late: no time to wait in, but what has arrived is taken
            drain_commands(bridge)
        start = clock()
        if timing.first_step_wall < 0.0:
            timing.first_step_wall = start
        add_start(start)
        if last_start is not None:
            periods.append(start - last_start)
            if start - next_tick > period:
                timing.late += 1
        last_start = start
        if start - next_tick > 10 * period:  # fell far behind (suspended?): do not try to catch up
            next_tick = start
        newest = commands.newest_wall()
        bridge.report_watchdog(watchdog.update(start, newest))
        step(None if watchdog.active else commands.efforts())
        publish_sensors()


def run(
    bridge: Bridge, stop: Stop, ok: Callable[[], bool], clock: Callable[[], float] = time.monotonic
) -> None:
    """The loop of the bridge's mode, until the run's ticks are done or ``stop``."""
    (run_lockstep if bridge.config.lockstep else run_realtime)(bridge, stop, ok, clock)
