"""The bridge's lockstep and real-time loops (mic_sim_bridge.rules.loops) without DDS: a fake
bridge with a wall clock of its own, messages in flight delivered one per executor spin, and
a test controller that answers each tick's sensors after a delay. The command book, intake,
watchdog and timing are the real ones. Each test's docstring states the rule."""

from __future__ import annotations

import functools
import heapq
import itertools
import random
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np

from helpers.rules_rig import Log
from mic_controller.scenario import load_scenario
from mic_sim_bridge.commands import CommandBook, Watchdog
from mic_sim_bridge.rules import loops
from mic_sim_bridge.rules.bridge_config import SPEC, command_arms, configure
from mic_sim_bridge.rules.command_intake import CommandIntake
from mic_sim_bridge.rules.run_timing import RunTiming

SPIN_COST_S = 1e-5  # what a spin costs on the fake clock, even one that handles nothing


def effort_command(names: list[str], effort: list[float], stamp_ns: int) -> Any:
    """What the intake reads of a deserialized mic_msgs/EffortCommand."""
    stamp = SimpleNamespace(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return SimpleNamespace(joint_names=names, effort=effort, header=SimpleNamespace(stamp=stamp))


class Controller:
    """Answers the sensors of each tick (the first sending that reaches it, from ``up_at``
    [s] on) with the effort ``tick`` on every joint, ``delay(tick)`` [s] later; None: silent.
    ``stamped``: one EffortCommand, else a Float64MultiArray per arm."""

    def __init__(
        self,
        delay: Callable[[int], float | None] = lambda _tick: 3e-4,
        up_at: float = 0.0,
        stamped: bool = True,
    ) -> None:
        self.delay, self.up_at, self.stamped = delay, up_at, stamped
        self.answered: set[int] = set()

    def on_sensors(self, bridge: FakeBridge, tick: int) -> None:
        if bridge.wall < self.up_at or tick in self.answered:
            return
        delay = self.delay(tick)
        if delay is None:
            return
        self.answered.add(tick)
        intake = bridge.intake
        if self.stamped:
            names = [n for _, joints, _ in bridge.arms for n in joints]
            msg = effort_command(names, [float(tick)] * len(names), tick * bridge.period_ns)
            bridge.send(delay, lambda: intake.take_message(msg))
            return
        for name, joints, _ in bridge.arms:
            data = SimpleNamespace(data=[float(tick)] * len(joints))
            callback = intake.arm_callback(name)
            bridge.send(delay, functools.partial(callback, data))


class FakeBridge:
    """A :class:`~mic_sim_bridge.rules.loops.Bridge` on a fake wall clock: what it published
    and stepped is kept in ``events``; a step costs ``step_s(tick)`` of wall time."""

    def __init__(
        self,
        controller: Controller | None = None,
        scenario: str = "paper_1dof",
        step_s: Callable[[int], float] = lambda _tick: 1e-4,
        listening_after: int = 0,
        **params: Any,
    ) -> None:
        values = SPEC.check(SPEC.defaults({"scenario": scenario, **params}))
        self.config = configure(load_scenario(scenario), values)
        self.period_ns = self.config.period_ns
        self.arms = command_arms(self.config.scenario, None)
        self.commands = CommandBook.create(self.arms)
        self.log = Log()
        self.wall = 0.0
        self.intake = CommandIntake(
            self.commands, self.period_ns, self.log, wall=self.clock, perf=self.clock
        )
        self.watchdog = Watchdog(self.config.watchdog_timeout_s)
        self.timing = RunTiming(self.period_ns * 1e-9)
        self.published_wall = 0.0
        self.tick = 0
        self.controller = controller or Controller()
        self.step_s = step_s
        self.listening_after = listening_after
        self.listen_calls = 0
        self.events: list[tuple[Any, ...]] = []
        self.spins: list[float] = []  # the timeouts of spin_once, the loops' own spins
        self.taken_directly = 0  # take_commands calls
        self._in_flight: list[tuple[float, int, Callable[[], Any]]] = []
        self._order = itertools.count()

    # the test's side
    def clock(self) -> float:
        return self.wall

    def send(self, delay: float, deliver: Callable[[], Any]) -> None:
        heapq.heappush(self._in_flight, (self.wall + delay, next(self._order), deliver))

    def kinds(self, kind: str) -> list[tuple[Any, ...]]:
        return [e for e in self.events if e[0] == kind]

    def steps(self) -> list[tuple[int, float | None]]:
        """Each step's tick and the effort it applied (the arms' first joint), None: held."""
        return [(tick, None if e is None else e[0][0]) for _, tick, e in self.kinds("step")]

    def _wait(self, timeout_s: float) -> None:
        """One executor spin: the first message to arrive within ``timeout_s`` is handled."""
        deadline = self.wall + timeout_s
        if self._in_flight and self._in_flight[0][0] <= deadline:
            arrival, _, deliver = heapq.heappop(self._in_flight)
            self.wall = max(self.wall, arrival)
            deliver()
        else:
            self.wall = deadline
        self.wall += SPIN_COST_S

    # the Bridge
    @property
    def finished(self) -> bool:
        return self.tick >= self.config.tick_limit

    def now_ns(self) -> int:
        return self.tick * self.period_ns

    def get_logger(self) -> Log:
        return self.log

    def spin_once(self, timeout_s: float) -> None:
        self.spins.append(timeout_s)
        self._wait(timeout_s)

    def wait_once(self, timeout_s: float) -> None:
        if not self.config.polling or self.intake.seen == 0:
            self._wait(timeout_s)
        elif not self.take_commands():
            self.wall += SPIN_COST_S

    def take_commands(self) -> int:
        self.taken_directly += 1
        taken = 0
        while self._in_flight and self._in_flight[0][0] <= self.wall:
            heapq.heappop(self._in_flight)[2]()
            taken += 1
        return taken

    def listens(self) -> bool:
        self.listen_calls += 1
        return self.listen_calls > self.listening_after

    def publish_sensors(self) -> None:
        self.events.append(("sensors", self.tick, self.wall))
        self.intake.sensors_sent(self.tick)
        self.published_wall = self.wall
        self.controller.on_sensors(self, self.tick)

    def publish_separate(self) -> None:
        self.events.append(("separate", self.tick))

    def publish_status(self) -> None:
        self.events.append(
            ("status", self.tick, self.timing.status_fields(self.intake.sensor_to_command))
        )

    def step(self, efforts: list[np.ndarray] | None) -> None:
        applied = None if efforts is None else [e.tolist() for e in efforts]
        self.events.append(("step", self.tick, applied))
        self.wall += self.step_s(self.tick)
        self.tick += 1
        if self.tick % self.config.status_period == 0:
            self.publish_status()

    def report_watchdog(self, change: str | None) -> None:
        if change:
            self.events.append(("watchdog", change, self.tick))


def random_delays(seed: int, low: float, high: float) -> Callable[[int], float]:
    rng = random.Random(seed)
    return lambda _tick: rng.uniform(low, high)


def run(bridge: FakeBridge, stop: Any = None) -> FakeBridge:
    loops.run(bridge, stop or SimpleNamespace(requested=False), lambda: True, bridge.clock)
    return bridge


# ----------------------------------------------------------------------------- lockstep


def test_lockstep_steps_each_tick_with_the_command_that_answers_it_however_late() -> None:
    """Whatever the controller's delays, every tick k is stepped with the command stamped k:
    the same steps, in the same order; each answer's sensor-to-command time is counted but
    tick 0's."""
    runs = []
    for seed in (1, 2):
        bridge = run(FakeBridge(Controller(random_delays(seed, 1e-4, 0.05)), max_ticks=60))
        runs.append(bridge.steps())
        assert not bridge.kinds("watchdog")
        assert bridge.intake.sensor_to_command.count == 59
        assert [e[1] for e in bridge.kinds("sensors")] == list(range(61))
    assert runs[0] == runs[1] == [(k, float(k)) for k in range(60)]


def test_lockstep_waits_for_the_first_command_resending_tick_zero() -> None:
    """Before the first command the world waits: tick 0's sensors and status go out again
    every 0.5 s until a controller answers; the run's wall time starts at that answer."""
    bridge = run(FakeBridge(Controller(up_at=1.2), max_ticks=5))
    tick0 = [wall for _, tick, wall in bridge.kinds("sensors") if tick == 0]
    assert len(tick0) == 4  # at 0, then after 0.5 s, 1 s, 1.5 s
    assert np.allclose(np.diff(tick0), 0.5, atol=0.01)
    assert len([e for e in bridge.kinds("status") if e[1] == 0]) == 4
    assert bridge.steps() == [(k, float(k)) for k in range(5)]
    assert tick0[-1] < bridge.timing.first_step_wall < tick0[-1] + 0.01
    assert not bridge.kinds("watchdog")


def test_lockstep_holds_the_arms_when_commands_stop_and_resumes_when_they_return() -> None:
    """Commands overdue by the lockstep timeout: the watchdog engages and the world steps on
    with the hold, a tick per wait for commands (5 ms) once a control period has gone by;
    the next answered tick releases it."""
    silent = range(20, 30)
    controller = Controller(lambda t: None if t in silent else 3e-4)
    bridge = run(FakeBridge(controller, max_ticks=40, lockstep_timeout_s=0.1))
    steps = dict(bridge.steps())
    assert all(steps[k] == float(k) for k in range(20))
    assert all(steps[k] is None for k in silent)
    assert all(steps[k] == float(k) for k in range(30, 40))
    assert bridge.kinds("watchdog") == [("watchdog", "engaged", 20), ("watchdog", "released", 30)]
    walls = {tick: wall for _, tick, wall in bridge.kinds("sensors")}
    assert walls[21] - walls[20] > 0.1  # the timeout
    assert all(1e-3 < walls[k + 1] - walls[k] < 6e-3 for k in range(21, 30))


def test_lockstep_takes_per_arm_commands_received_after_the_sensors() -> None:
    """Without stamped commands a tick is answered once every arm got a command after its
    sensors went out (the dual-arm world: both arms)."""
    bridge = run(FakeBridge(Controller(stamped=False), scenario="dual_arm_box", max_ticks=20))
    assert [(t, e[0][0], e[1][0]) for _, t, e in bridge.kinds("step")] == [
        (k, float(k), float(k)) for k in range(20)
    ]
    assert not bridge.intake.stamped_seen


def test_separate_after_command_sends_each_ticks_separate_topics_before_it_steps() -> None:
    bridge = run(FakeBridge(max_ticks=10, separate_after_command=True))
    order = [e[:2] for e in bridge.events if e[0] in ("separate", "step")]
    expected = [(kind, k) for k in range(10) for kind in ("separate", "step")]
    assert order == [*expected, ("separate", 10)]  # the last tick's too: the recording ends with it


def test_a_stop_ends_the_lockstep_loop_before_the_next_step() -> None:
    stop = SimpleNamespace(requested=False)

    def delay(tick: int) -> float:
        stop.requested = tick == 7
        return 3e-4

    bridge = run(FakeBridge(Controller(delay), max_ticks=50), stop)
    assert bridge.steps()[-1] == (6, 6.0)


def test_with_start_after_subscriber_no_sensor_goes_out_before_it_listens() -> None:
    """The bridge spins, warns once after 5 s, and starts once that node listens."""
    bridge = run(FakeBridge(max_ticks=3, start_after_subscriber="mic_record", listening_after=150))
    first = bridge.kinds("sensors")[0]
    assert first[1] == 0 and first[2] >= 150 * 0.05
    assert bridge.spins[:150] == [0.05] * 150
    warnings = [m for level, m in bridge.log.lines if level == "warning"]
    assert warnings == [
        "not stepping yet: waiting for node 'mic_record' to subscribe to the sensor topics "
        "(parameter start_after_subscriber)"
    ]
    assert ("info", "mic_record subscribes to the sensor topics: stepping") in bridge.log.lines
    assert bridge.steps() == [(0, 0.0), (1, 1.0), (2, 2.0)]


# ----------------------------------------------------------------------------- real time


def test_real_time_steps_on_the_wall_clock_with_the_latest_commands() -> None:
    """A tick a period after the last, with the latest commands received: here the answer to
    the sensors that went out at the end of the last step."""
    bridge = run(FakeBridge(max_ticks=100, mode="realtime"))
    assert bridge.steps() == [(k, float(k)) for k in range(100)]
    assert not bridge.kinds("watchdog")
    report = bridge.timing.tick_timing.report(bridge.timing.late)
    assert report["ticks"] == 100 and bridge.timing.late == 0
    assert report["jitter_s"]["max"] < 5e-5
    assert bridge.intake.sensor_to_command.count == 99
    assert not [s for s in bridge.spins if s == 0.0]  # never late: nothing drained


def test_a_late_real_time_tick_takes_what_has_arrived_and_is_counted() -> None:
    """A step that overruns makes the next tick late: it drains the commands already received
    (spinning until none is left) and counts as late; after falling more than 10 periods
    behind the clock starts over instead of catching up."""
    costs = {30: 3.5e-3, 60: 0.02}
    bridge = run(FakeBridge(step_s=lambda t: costs.get(t, 1e-4), max_ticks=100, mode="realtime"))
    assert bridge.timing.late >= 2
    assert 0.0 in bridge.spins  # drained
    starts = [wall for _, tick, wall in bridge.kinds("sensors")]
    gaps = np.diff(starts)
    assert gaps.max() > 0.02 and np.median(gaps) < 1.1e-3
    # After the 20 ms step the ticks do not come in a burst of 20.
    late_after = sum(1 for g in gaps[61:] if g < 0.5e-3)
    assert late_after <= 1
    assert all(e is not None for t, e in bridge.steps() if t > 0)


def test_polling_drains_late_ticks_without_the_executor() -> None:
    bridge = run(
        FakeBridge(
            step_s=lambda t: 3e-3 if t == 30 else 1e-4, max_ticks=50, mode="realtime", wait="poll"
        )
    )
    assert bridge.timing.late >= 1
    assert bridge.taken_directly > 0
    assert 0.0 not in bridge.spins


def test_real_time_holds_the_arms_when_commands_stop_for_the_command_timeout() -> None:
    silent = range(50, 250)
    controller = Controller(lambda t: None if t in silent else 3e-4)
    bridge = run(FakeBridge(controller, max_ticks=300, mode="realtime", command_timeout_s=0.05))
    changes = bridge.kinds("watchdog")
    assert [c[1] for c in changes] == ["engaged", "released"]
    engaged, released = changes[0][2], changes[1][2]
    assert 95 <= engaged <= 105  # 50 ms after the last command (tick 49's answer)
    assert released == 250  # the first command back (the answer to tick 250's sensors)
    steps = dict(bridge.steps())
    assert all(steps[k] == 49.0 for k in range(50, engaged))  # the last command held
    assert all(steps[k] is None for k in range(engaged, released))
    assert all(steps[k] == float(k) for k in range(released, 300))


def test_real_time_with_start_after_command_starts_its_clock_at_the_first_command() -> None:
    bridge = run(
        FakeBridge(Controller(up_at=1.2), max_ticks=20, mode="realtime", start_after_command=True)
    )
    tick0 = [wall for _, tick, wall in bridge.kinds("sensors") if tick == 0]
    assert len(tick0) == 4  # re-sent every 0.5 s; the 1.5 s one is answered
    assert bridge.timing.first_step_wall > 1.5
    assert bridge.steps()[0] == (0, 0.0)  # the first command, applied at once
    assert not bridge.kinds("watchdog")
    assert any(m.startswith("first command after 1.5") for _, m in bridge.log.lines)
    warnings = [m for level, m in bridge.log.lines if level == "warning"]
    assert warnings == []  # 1.5 s: within the patience
