"""Reports of several runs: JSON, and a Markdown table with one column per run."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

Row = tuple[str, Callable[[dict[str, Any]], Any], str]


def _get(*keys: str) -> Callable[[dict[str, Any]], Any]:
    def read(report: dict[str, Any]) -> Any:
        value: Any = report
        for key in keys:
            if not isinstance(value, dict):
                return None
            value = value.get(key)
        return value

    return read


def _max_over_arms(group: str, key: str) -> Callable[[dict[str, Any]], Any]:
    def read(report: dict[str, Any]) -> Any:
        arms = report.get("tracking", {}).get(group, {})
        values = [v.get(key) for v in arms.values() if v.get(key) is not None]
        return max(values) if values else None

    return read


def _saturation(report: dict[str, Any]) -> Any:
    sat = report.get("saturation", {})
    if sat.get("fraction") is None:
        return None
    return f"{sat['ticks_saturated']} ({100.0 * sat['fraction']:.1f} %)"


def _window(report: dict[str, Any]) -> Any:
    a, b = report["window_s"]
    return f"{a:g}-{b:g}"


def _ms(*keys: str) -> Callable[[dict[str, Any]], Any]:
    read = _get(*keys)

    def in_ms(report: dict[str, Any]) -> Any:
        value = read(report)
        return None if value is None else 1e3 * value

    return in_ms


def _model_vs_world(report: dict[str, Any]) -> Any:
    """``key: controller / world`` for each scenario key where they differ; None: no
    effective scenarios recorded; "same" when they agree."""
    views = report.get("model_vs_world")
    if not views:
        return None
    diffs = views.get("differences") or {}
    return "; ".join(f"{k}: {d['controller']} / {d['world']}" for k, d in diffs.items()) or "same"


ROWS: list[Row] = [
    ("scenario", _get("scenario"), ""),
    ("model vs world (controller / world)", _model_vs_world, ""),
    ("law / estimator", lambda r: f"{r.get('law') or '-'} / {r.get('estimator') or '-'}", ""),
    ("complete file", lambda r: "yes" if r["complete"] else "no (truncated)", ""),
    ("duration", _get("duration_s"), "s"),
    ("oscillation window", _window, "s"),
    ("first contact t_contact", _get("contact", "t_contact_s"), "s"),
    ("final error e_final (1-DOF)", _get("e_final_m"), "m"),
    ("most negative f_c, fc_min (1-DOF)", _get("fc_min_n"), "N"),
    ("contact force peak-to-peak in window", _get("contact", "fc_pp_n"), "N"),
    ("oscillation frequency", _get("contact", "osc_freq_hz"), "Hz"),
    ("largest applied force (1-DOF)", _get("f_applied_max_n"), "N"),
    ("contact force peak |f_c|", _get("contact", "fc_peak_n"), "N"),
    ("steady contact force (window)", _get("contact", "fc_steady_n"), "N"),
    ("object position error RMS", _get("tracking", "object_position_error_rms_m"), "m"),
    ("object position error final", _get("tracking", "object_position_error_final_m"), "m"),
    ("object orientation error RMS", _get("tracking", "object_orientation_error_rms_rad"), "rad"),
    (
        "end-effector position error RMS (worst arm)",
        _max_over_arms("end_effectors", "position_error_rms_m"),
        "m",
    ),
    ("internal force RMS", _get("internal_force", "rms_n"), "N"),
    ("internal force max", _get("internal_force", "max_n"), "N"),
    ("estimator error RMS |f_c_hat - f_c|", _get("estimator_error", "force_error_rms_n"), "N"),
    ("ticks with a saturated effort", _saturation, ""),
    ("latency sensor-to-command median", _ms("timing", "latency_s", "median"), "ms"),
    ("latency sensor-to-command p99", _ms("timing", "latency_s", "p99"), "ms"),
    ("compute time median", _ms("timing", "compute_time_s", "median"), "ms"),
    ("missed ticks", _get("timing", "missed_ticks"), ""),
    ("wall-clock jitter of /joint_states (std)", _ms("timing", "wall_interval_s", "std_s"), "ms"),
]


def format_value(value: Any) -> str:
    """Numbers with 4 significant digits, None as a dash."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "-" if not math.isfinite(value) else f"{value:.4g}"
    return str(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_table(reports: Sequence[dict[str, Any]]) -> str:
    """The runs side by side: one row per metric, one column per run."""
    names = [Path(r["file"]).name for r in reports]
    lines = [
        "| metric | unit | " + " | ".join(_cell(n) for n in names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    for label, read, unit in ROWS:
        values = [format_value(read(r)) for r in reports]
        if all(v == "-" for v in values):
            continue
        lines.append(f"| {_cell(label)} | {unit} | " + " | ".join(_cell(v) for v in values) + " |")
    problems = [f"- {Path(r['file']).name}: {p}" for r in reports for p in r.get("problems", [])]
    if problems:
        lines += ["", "Problems:", *problems]
    return "\n".join(lines) + "\n"


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def to_json(reports: Sequence[dict[str, Any]]) -> str:
    """One JSON object for one run (keys as the case study's ``--json``), a list for several."""
    body: Any = _clean(reports[0]) if len(reports) == 1 else [_clean(r) for r in reports]
    return json.dumps(body, indent=2, allow_nan=False)
