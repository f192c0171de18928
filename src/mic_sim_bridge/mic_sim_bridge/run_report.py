"""The lines mic_run prints about a run: its progress, its closing timing, its recording
after a failure, its headline metrics. Pure formatting (and reading the bridge's timing
report); no process, no ROS."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from mic_sim_bridge.supervisor import describe_exit

# The metrics of mic_analyze's report mic_run shows at the end, when the run has them.
HEADLINE = ("t_contact_s", "e_final_m", "fc_min_n", "fc_pp_n", "osc_freq_hz", "f_applied_max_n")


class Progress:
    """A progress bar in sim time on a terminal, plain lines (every 10 %) otherwise."""

    def __init__(self, duration: float) -> None:
        self.duration = duration
        self.tty = sys.stdout.isatty()
        self._last_decile = -1

    def show(self, sim_time: float, rtf: float | None) -> None:
        """``sim_time`` [s] reached, at ``rtf`` (sim seconds per wall second so far; None at
        the first status, which has nothing to count from)."""
        fraction = min(1.0, sim_time / self.duration) if self.duration > 0 else 1.0
        speed = f"  ({rtf:4.2f}x real time)" if rtf is not None else ""
        if self.tty:
            bar = "#" * int(30 * fraction)
            line = f"\r  [{bar:<30}] {sim_time:6.2f} / {self.duration:.2f} s sim{speed}"
            print(line, end="", flush=True)
        elif (decile := int(10 * fraction + 1e-9)) > self._last_decile:  # 1.2 / 3 is 0.3999...
            self._last_decile = decile
            line = f"  {100 * fraction:3.0f} %  {sim_time:6.2f} / {self.duration:.2f} s sim{speed}"
            print(line, flush=True)

    def done(self) -> None:
        if self.tty:
            print()


def closing_timing(timing_file: Path, duration: float, seen_s: float, seen_wall: float) -> str:
    """The run's wall time and real-time factor as the bridge measured them from its first step
    (its timing report), else as mic_run saw them: ``seen_s`` [s] of sim time in ``seen_wall``
    [s] between the first and the last /sim/status it received."""
    try:
        report = json.loads(timing_file.read_text())
        wall, rtf = float(report["wall_s"]), float(report["real_time_factor"])
    except (OSError, ValueError, KeyError, TypeError):
        rtf = seen_s / seen_wall if seen_wall > 0 else 0.0
        return (
            f"{duration:g} s of sim time; {seen_s:.2f} s of it in {seen_wall:.1f} s of wall time "
            f"({rtf:.2f}x real time; the bridge's timing report is missing)"
        )
    return f"{duration:g} s of sim time in {wall:.1f} s of wall time ({rtf:.2f}x real time)"


def recording_after_failure(mcap: Path, codes: dict[str, int]) -> str:
    """One line on the recording of a run that a failed child ended."""
    code = codes.get("mic_record")
    if code == 0:
        return f"mic_run: recording (closed cleanly, up to the failure): {mcap}"
    if code is None:
        return "mic_run: no recording (mic_record was not started)"
    return f"mic_run: recording (truncated: mic_record {describe_exit(code)}): {mcap}"


def print_headline(report: str) -> None:
    try:
        data = json.loads(report)
    except json.JSONDecodeError:
        return
    runs = data.get("runs", [data]) if isinstance(data, dict) else data
    for run in runs:
        metrics = run.get("metrics", run) if isinstance(run, dict) else {}
        shown = {k: metrics[k] for k in HEADLINE if k in metrics}
        if not shown:
            shown = {k: v for k, v in list(metrics.items())[:8] if not isinstance(v, dict | list)}
        print("mic_run: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in shown.items()))


def _fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
