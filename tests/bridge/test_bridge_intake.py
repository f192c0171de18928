"""The bridge's command intake and run timing (mic_sim_bridge.rules.command_intake,
run_timing) without DDS: refusals counted and logged at most once a second per cause, the
layout read in place, the sensor-to-command time of each answered tick, the /sim/status
figures and the timing report."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from helpers.rules_rig import Log
from mic_sim_bridge.commands import CommandBook
from mic_sim_bridge.rules.command_intake import SENT_TICKS, CommandIntake
from mic_sim_bridge.rules.run_timing import RunTiming, finished_line, report_lines
from mic_sim_bridge.timing import DurationHistogram

MS = 1_000_000
NAMES = ["left_j1", "left_j2", "right_j1"]


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def command(names: list[str], effort: list[float], stamp_ns: int) -> Any:
    stamp = SimpleNamespace(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return SimpleNamespace(joint_names=names, effort=effort, header=SimpleNamespace(stamp=stamp))


class Image:
    """What the intake reads of an EffortCommand read in place."""

    def __init__(self, effort: list[float], stamp_ns: int) -> None:
        self.effort, self.stamp_ns = np.array(effort), stamp_ns

    def field(self, name: str) -> np.ndarray:
        assert name == "effort"
        return self.effort

    def stamp(self) -> Any:
        return SimpleNamespace(get_ns=lambda: self.stamp_ns)


def make() -> tuple[CommandIntake, Clock, Log]:
    book = CommandBook.create(
        [("left", NAMES[:2], np.array([5.0, 0.0])), ("right", NAMES[2:], np.zeros(1))]
    )
    clock, log = Clock(), Log()
    return CommandIntake(book, MS, log, wall=clock, perf=clock), clock, log


def test_a_good_stamped_command_is_kept_and_its_layout_then_read_in_place() -> None:
    intake, clock, _ = make()
    assert intake.take_message(command(NAMES, [1.0, 2.0, 3.0], 4 * MS))
    assert intake.stamped_seen and intake.seen == 1
    assert intake.book.complete_for(4 * MS)
    intake.take_image(Image([4.0, 5.0, 6.0], 5 * MS))
    assert intake.seen == 2 and intake.book.complete_for(5 * MS)
    assert [e.tolist() for e in intake.book.efforts()] == [[4.0, 5.0], [6.0]]
    assert intake.book.arms[0].received_wall == clock.now


def test_each_refusal_is_counted_and_logged_at_most_once_a_second_per_cause() -> None:
    intake, clock, log = make()
    refusals = [
        (lambda: intake.take_message(command([], [], MS)), "empty"),
        (lambda: intake.take_message(command(["ghost"], [1.0], MS)), "unknown_joint"),
        (lambda: intake.take_message(command(NAMES, [1.0, np.nan, 0.0], MS)), "non_finite"),
        (lambda: intake.arm_callback("left")(SimpleNamespace(data=[1.0])), "wrong_length"),
        (lambda: intake.undecodable(ValueError("short")), "undecodable"),
    ]
    for refuse, _ in refusals:
        refuse()
        refuse()
    assert intake.book.rejected == 10 and intake.seen == 10
    assert not intake.stamped_seen
    causes = [m.split("(")[1].split(")")[0] for level, m in log.lines if level == "error"]
    assert causes == [cause for _, cause in refusals]  # each once within the second
    assert all(m.endswith("holding the last good command") for _, m in log.lines)
    assert (
        "error",
        "command rejected (undecodable): undecodable effort command (ValueError);"
        " holding the last good command",
    ) in log.lines
    clock.now += 1.0
    refusals[0][0]()
    assert len(log.lines) == len(refusals) + 1


def test_a_clipped_command_is_taken_with_a_warning() -> None:
    intake, _, log = make()
    assert intake.take_message(command(NAMES, [9.0, 2.0, 3.0], MS))
    assert intake.book.efforts()[0].tolist() == [5.0, 2.0]
    assert intake.book.clipped == 1
    assert [level for level, _ in log.lines] == ["warning"]
    assert "were clipped" in log.lines[0][1]


def test_a_tick_is_answered_by_its_stamps_once_stamped_commands_came_else_by_arrival() -> None:
    intake, clock, _ = make()
    sent = clock.now
    assert not intake.answered(0, sent)
    clock.now += 1e-3
    intake.arm_callback("left")(SimpleNamespace(data=[1.0, 2.0]))
    assert not intake.answered(0, sent)  # the right arm has not answered
    intake.arm_callback("right")(SimpleNamespace(data=[3.0]))
    assert intake.answered(0, sent) and not intake.answered(0, clock.now + 1.0)
    intake.take_message(command(NAMES, [0.0, 0.0, 0.0], 7 * MS))
    assert intake.answered(7 * MS, clock.now + 1.0)  # stamps from now on
    assert not intake.answered(8 * MS, sent)


def test_the_sensor_to_command_time_runs_from_a_ticks_first_sending_to_its_answer() -> None:
    intake, clock, _ = make()
    latency = intake.sensor_to_command
    intake.sensors_sent(0)
    clock.now += 0.5
    intake.take_message(command(NAMES, [0.0] * 3, 0))
    assert latency.count == 0  # tick 0 (the start-up handshake) is not counted
    intake.sensors_sent(1)
    clock.now += 0.002
    intake.sensors_sent(1)  # re-sent: still counted from the first sending
    clock.now += 0.001
    intake.take_message(command(NAMES, [0.0] * 3, 1 * MS))
    assert latency.count == 1 and latency.max_s == pytest.approx(0.003)
    intake.take_message(command(NAMES, [1.0] * 3, 1 * MS))  # the same tick again
    assert latency.count == 1
    intake.sensors_sent(2)
    intake.take_message(command(NAMES, [0.0] * 3, 2 * MS + 1))  # not a tick's stamp
    assert latency.count == 1
    # A tick older than the kept send times: its slot went to a newer tick.
    for tick in range(3, 3 + SENT_TICKS + 1):
        intake.sensors_sent(tick)
    intake.take_message(command(NAMES, [0.0] * 3, 3 * MS))
    assert latency.count == 1
    intake.take_message(command(NAMES, [0.0] * 3, (3 + SENT_TICKS) * MS))
    assert latency.count == 2


def test_the_status_figures_cover_the_time_since_the_last_status() -> None:
    timing = RunTiming(1e-3)
    latency = DurationHistogram()
    assert timing.status_fields(latency) == {"ticks_late": 0}
    timing.periods.extend([1e-3, 1.5e-3, 0.75e-3])
    timing.step_times.extend([1e-4, 3e-4])
    timing.late = 2
    for d in (1e-3, 2e-3, 3e-3):
        latency.add(d)
    fields = timing.status_fields(latency)
    assert fields["tick_period_mean_s"] == pytest.approx(3.25e-3 / 3)
    assert fields["tick_jitter_max_s"] == pytest.approx(0.5e-3)
    assert fields["step_wall_time_mean_s"] == pytest.approx(2e-4)
    assert fields["ticks_late"] == 2
    assert fields["sensor_to_command_count"] == 3
    assert fields["sensor_to_command_max_s"] == 3e-3
    assert fields["sensor_to_command_median_s"] == pytest.approx(2e-3, abs=5e-6)
    assert timing.periods == [] and timing.step_times == []
    assert "tick_period_mean_s" not in timing.status_fields(latency)


def test_the_timing_report_of_each_mode() -> None:
    timing = RunTiming(1e-3)
    latency = DurationHistogram()
    report = timing.report("lockstep", 0, 0.0, 5.0, latency)
    assert report["wall_s"] is None and report["real_time_factor"] is None
    assert report_lines(report) == []
    timing.first_step_wall = 10.0
    latency.add(2e-3)
    report = timing.report("lockstep", 500, 0.5, 11.0, latency)
    assert list(report) == [
        "mode",
        "ticks_stepped",
        "wall_s",
        "real_time_factor",
        "sensor_to_command_s",
    ]
    assert (report["wall_s"], report["real_time_factor"]) == (1.0, 0.5)
    assert report_lines(report) == [
        "sensor-to-command at the bridge: 1 ticks, median 2.000 ms, p99 2.000 ms, max 2.000 ms"
    ]
    for k in range(4):
        timing.tick_timing.add_start(10.0 + k * 1.1e-3)
    timing.late = 1
    report = timing.report("realtime", 4, 0.004, 11.0, latency)
    assert report["ticks"] == 4 and report["ticks_late"] == 1
    assert report_lines(report)[0].startswith("real-time timing: 4 ticks, 1 late (25.00 %)")


def test_the_finished_line() -> None:
    assert finished_line(30, 0.03, None) == "scenario finished after 30 ticks (0.030 s sim time)"
    assert finished_line(2000, 2.0, 4.0) == (
        "scenario finished after 2000 ticks (2.000 s sim time, 4.00 s of wall time from the "
        "first step: 0.50x real time)"
    )
