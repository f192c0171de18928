"""mic_run's closing line on the run's timing: the bridge's own figures when it wrote them."""

from __future__ import annotations

import json
from pathlib import Path

from mic_sim_bridge.run_report import closing_timing


def test_the_closing_line_takes_the_bridges_wall_time_and_factor(tmp_path: Path) -> None:
    report = tmp_path / "sim_timing.json"
    report.write_text(
        json.dumps({"wall_s": 2.846, "real_time_factor": 0.7027, "ticks_stepped": 2000})
    )
    # What mic_run saw itself (0.8 s between the first and last status it got) is not used.
    line = closing_timing(report, 2.0, 1.9, 0.8)
    assert line == "2 s of sim time in 2.8 s of wall time (0.70x real time)"


def test_without_the_bridges_report_it_says_what_it_saw_and_that_the_report_is_missing(
    tmp_path: Path,
) -> None:
    for content in (None, "{not json", json.dumps({"wall_s": 1.0})):
        report = tmp_path / "sim_timing.json"
        if content is None:
            report.unlink(missing_ok=True)
        else:
            report.write_text(content)
        line = closing_timing(report, 2.0, 1.5, 2.0)
        assert line == (
            "2 s of sim time; 1.50 s of it in 2.0 s of wall time "
            "(0.75x real time; the bridge's timing report is missing)"
        ), content
