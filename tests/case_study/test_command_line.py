"""The command line of ``python -m mic_controller.case_study``: JSON, plots, bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mic_controller import case_study as cs

ISSUE_KEYS = {
    "t_contact_s",
    "e_final_m",
    "fc_min_n",
    "fc_pp_n",
    "osc_freq_hz",
    "f_applied_max_n",
    "diverged",
}


def test_cli_json_prints_one_object_with_the_metrics(capsys: pytest.CaptureFixture[str]) -> None:
    assert cs.main(["--law", "oic", "--duration", "2", "--json", "--window", "1.8", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= ISSUE_KEYS
    assert out["law"] == "oic" and out["window_s"] == [1.8, 2.0]
    assert out["t_contact_s"] == pytest.approx(1.646, abs=0.01)
    assert out["diverged"] is False


CLI_BOTH_LAWS = ("--law", "mic,oic", "--duration", "0.5", "--json", "--plot")


def test_cli_runs_as_a_module_and_plots_mic_left_and_oic_right(tmp_path: Path) -> None:
    png = tmp_path / "fig4.png"
    done = subprocess.run(
        [sys.executable, "-m", "mic_controller.case_study", *CLI_BOTH_LAWS, str(png)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert set(out) == {"mic", "oic"} and set(out["mic"]) >= ISSUE_KEYS
    assert out["mic"]["t_contact_s"] is None  # not yet at 0.5 s
    assert png.stat().st_size > 20_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["--law", "pid"],
        ["--law", "mic,mic"],
        ["--kp", "-1"],
        ["--m-des", "0"],
        ["--kd", "nan"],
        ["--duration", "0"],
        ["--b2", "x"],
        ["--estimator", "magic"],
        ["--window", "8", "7"],
        ["--window", "1", "20"],
        ["--plot", "/no/such/dir/out.png"],
    ],
)
def test_cli_rejects_a_bad_argument_with_one_line_and_exit_status_2(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cs.main(argv)
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "error: argument" in lines[0]
