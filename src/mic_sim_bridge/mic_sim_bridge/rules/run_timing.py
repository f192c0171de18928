"""The bridge's timing, ROS-free: what the loops measure, the figures each /sim/status carries,
and the run's timing report (``timing_report``, and its summary in the log)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mic_sim_bridge.timing import DurationHistogram, TickTiming


class RunTiming:
    """What the loops and the plant's steps measure, for a control period of ``period_s``."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        # When the loop began: lockstep's first answer, real time's first tick [s, monotonic].
        self.first_step_wall = -1.0
        self.tick_timing = TickTiming(period_s)  # real time: the tick starts
        # Real time: tick start to tick start [s], since the last status.
        self.periods: list[float] = []
        self.late = 0  # real time: ticks that started more than a period late
        self.step_times: list[float] = []  # the plant's steps since the last status [s, wall]

    def status_fields(self, sensor_to_command: DurationHistogram) -> dict[str, Any]:
        """The timing fields of a /sim/status (those without a figure yet left out), the
        periods and step times since the last one then forgotten."""
        fields: dict[str, Any] = {}
        if self.periods:
            periods = np.asarray(self.periods)
            fields["tick_period_mean_s"] = float(periods.mean())
            fields["tick_jitter_max_s"] = float(np.abs(periods - self.period_s).max())
        fields["ticks_late"] = self.late
        if self.step_times:
            fields["step_wall_time_mean_s"] = float(np.mean(self.step_times))
        latency = sensor_to_command
        if latency.count:
            fields["sensor_to_command_count"] = latency.count
            fields["sensor_to_command_median_s"] = latency.percentile(50) or 0.0
            fields["sensor_to_command_p99_s"] = latency.percentile(99) or 0.0
            fields["sensor_to_command_max_s"] = latency.max_s
        self.periods.clear()
        self.step_times.clear()
        return fields

    def wall_s(self, now: float) -> float | None:
        """Wall time from the first step to ``now`` [s, monotonic]; None before a step."""
        return now - self.first_step_wall if self.first_step_wall >= 0.0 else None

    def report(
        self,
        mode: str,
        ticks: int,
        sim_s: float,
        now: float,
        sensor_to_command: DurationHistogram,
    ) -> dict[str, Any]:
        """The run's timing report after ``ticks`` steps (``sim_s`` of sim time) at ``now``."""
        wall = self.wall_s(now)
        report: dict[str, Any] = {
            "mode": mode,
            "ticks_stepped": ticks,
            "wall_s": wall,  # from the first step to the end of the run
            "real_time_factor": sim_s / wall if wall else None,
        }
        if mode == "realtime":
            report.update(self.tick_timing.report(self.late))
        report["sensor_to_command_s"] = sensor_to_command.summary()
        return report


def report_lines(report: dict[str, Any]) -> list[str]:
    """The timing report's summary, for the log."""
    lines = []
    jitter = report.get("jitter_s", {})
    if jitter.get("p99") is not None:
        lines.append(
            f"real-time timing: {report['ticks']} ticks, {report['ticks_late']} late "
            f"({100 * report['late_fraction']:.2f} %), tick jitter median {1e3 * jitter['p50']:.3f} ms, "
            f"p99 {1e3 * jitter['p99']:.3f} ms, max {1e3 * jitter['max']:.3f} ms"
        )
    latency = report["sensor_to_command_s"]
    if latency["count"]:
        lines.append(
            f"sensor-to-command at the bridge: {latency['count']} ticks, median "
            f"{1e3 * latency['p50']:.3f} ms, p99 {1e3 * latency['p99']:.3f} ms, "
            f"max {1e3 * latency['max']:.3f} ms"
        )
    return lines


def finished_line(ticks: int, sim_s: float, wall: float | None) -> str:
    """The line the node logs when the scenario's ticks are done."""
    text = f"scenario finished after {ticks} ticks ({sim_s:.3f} s sim time"
    if wall:
        text += f", {wall:.2f} s of wall time from the first step: {sim_s / wall:.2f}x real time"
    return text + ")"


def save(report: dict[str, Any], path: str) -> str | None:
    """Write ``report`` as JSON to ``path`` (nothing for an empty path); the error, if any."""
    if not path:
        return None
    try:
        Path(path).write_text(json.dumps(report, indent=2))
    except OSError as exc:
        return f"timing_report {path}: {exc}"
    return None
