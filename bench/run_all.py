"""`make bench`: every benchmark, its JSON in bench/results/, and a Markdown summary.

    python bench/run_all.py [--quick]

--quick shortens the runs (a smoke test of the benchmarks, not numbers to quote).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from _bench_common import CpuTimes, cache_probe, pct, steal_since

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def run(script: str, out: Path, *args: str) -> dict[str, Any]:
    """Run one benchmark script; its JSON, with the stolen share of the CPU time added."""
    print(f"\n##### {script} {' '.join(args)}", flush=True)
    cpu = CpuTimes.now()
    subprocess.run([sys.executable, str(HERE / script), "--json", str(out), *args], check=True)
    data: dict[str, Any] = json.loads(out.read_text())
    data["cpu_steal_fraction"] = steal_since(cpu)
    out.write_text(json.dumps(data, indent=2) + "\n")
    return data


def fmt(value: Any, scale: float = 1.0, digits: int = 2) -> str:
    if value is None:
        return "-"
    return f"{value * scale:.{digits}f}"


def cache_probe_lines(probes: list[dict[str, float]]) -> list[str]:
    """The summary's sentence on _bench_common.cache_probe, at the start and end of the run."""
    if not probes:
        return []
    told = "; ".join(
        f"{when}: {p['back_to_back_us']:.1f} us back to back, {p['after_1ms_busy_us']:.1f} us "
        f"after 1 ms of busy loop ({p['ratio']:.1f}x)"
        for when, p in zip(("at the start", "at the end"), probes, strict=False)
    )
    return [
        f"How cold a tick starts on this machine (a few lines of Python and numpy): {told}. "
        "Every tick of the closed loop starts after ~1 ms of other work, so its figures move "
        "with this ratio as much as with the code.",
        "",
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument(
        "--summary-only",
        action="store_true",
        help="write summary.md from the results/*.json of the last run, running nothing",
    )
    args = parser.parse_args()
    RESULTS.mkdir(exist_ok=True)
    started = time.monotonic()
    quick = args.quick
    probes = [] if args.summary_only else [cache_probe()]
    if args.summary_only:
        step, analysis, loop = (
            json.loads((RESULTS / f"{name}.json").read_text())
            for name in ("controller_step", "analysis", "closed_loop")
        )
        node_file = RESULTS / "node_tick.json"  # since 2026-12-17 20:00 UTC
        node = json.loads(node_file.read_text()) if node_file.exists() else {}
        total_s = loop.get("total_benchmark_s")
    else:
        step = run(
            "controller_step.py",
            RESULTS / "controller_step.json",
            *(["--ticks", "500"] if quick else []),
        )
        node = run(
            "node_tick.py", RESULTS / "node_tick.json", *(["--ticks", "400"] if quick else [])
        )
        analysis = run(
            "analysis.py",
            RESULTS / "analysis.json",
            "--seconds",
            "5" if quick else "60",
            "--repeat",
            "1" if quick else "3",
        )
        loop = run(
            "closed_loop.py",
            RESULTS / "closed_loop.json",
            "--seconds",
            "2" if quick else "5",
            "--realtime-seconds",
            "5" if quick else "60",
        )
        total_s = time.monotonic() - started
        probes.append(cache_probe())
        loop["total_benchmark_s"] = total_s  # for a later --summary-only
        loop["cache_probe"] = probes  # at the start and at the end
        (RESULTS / "closed_loop.json").write_text(json.dumps(loop, indent=2) + "\n")
    lines = [
        "# Benchmarks (one run of `make bench` on this machine)",
        "",
        "Each figure is measured next to its floor in the same run; ratios are what to compare.",
        "",
        "CPU time stolen by the hypervisor (/proc/stat) while each benchmark ran: "
        f"controller_step {pct(step.get('cpu_steal_fraction'))}, "
        f"node_tick {pct(node.get('cpu_steal_fraction'))}, "
        f"analysis {pct(analysis.get('cpu_steal_fraction'))}, "
        f"closed_loop {pct(loop.get('cpu_steal_fraction'))} (each closed-loop run's own in its "
        "row). Steal slows the figure and its floor alike only if it falls on both evenly: "
        "rows from a run with more than a few percent are weaker evidence.",
        "",
        *cache_probe_lines(loop.get("cache_probe", [])),
        "| target | figure | floor | ratio | target ratio |",
        "|---|---|---|---|---|",
    ]
    for row in step.get("rows", []):
        lines.append(
            f"| controller tick, {row['figure']['name']} | {fmt(row['figure']['median_us'], digits=1)} us | "
            f"{fmt(row['floor']['median_us'], digits=1)} us ({row['floor']['name']}) | {fmt(row['ratio'])} | "
            f"{row.get('target_ratio') or '-'} |"
        )
    for row in node.get("rows", []):
        lines.append(
            f"| {row['figure']['name']}: what the node adds around the law | {fmt(row['figure']['median_us'], digits=1)} us | "
            f"{fmt(row['floor']['median_us'], digits=1)} us ({row['floor']['name']}) | {fmt(row['ratio'])} | - |"
        )
    for row in analysis.get("rows", []):
        lines.append(
            f"| analysis, {row['figure']['name']} | {fmt(1e6 / row['figure']['median_us'], digits=0)} msg/s | "
            f"{fmt(1e6 / row['floor']['median_us'], digits=0)} msg/s ({row['floor']['name']}) | "
            f"{fmt(row['floor']['median_us'] / row['figure']['median_us'])} (rate) | >= 0.5 |"
        )
    for scenario in ("paper_1dof", "dual_arm_box"):
        s = loop.get(f"sim_step_{scenario}", {})
        lines.append(
            f"| sim_node lockstep + echo, {scenario} | {fmt(s.get('ticks_per_s'), digits=0)} ticks/s | "
            f"{fmt(s.get('floor_ticks_per_s'), digits=0)} ticks/s (plant alone) | {fmt(s.get('ratio'))} | - |"
        )
    for scenario, target in (("paper_1dof", "RTF >= 3 (aim)"), ("dual_arm_box", "RTF >= 1, aim 2")):
        s = loop.get(f"loop_{scenario}", {})
        defaults = [r for r in s.get("default_rtfs") or [] if math.isfinite(r)]  # nan: no read
        # The figure: the median of every run with the defaults (the first and one after each
        # lever), which the VM's drift moves less than any one of them.
        rtf = statistics.median(defaults) if len(defaults) > 1 else s.get("rtf")
        figure = (
            f"{fmt(rtf)}x, the median of {len(defaults)} runs with the defaults "
            f"({min(defaults):.2f}-{max(defaults):.2f}x; the first {fmt(s.get('rtf'))}x)"
            if len(defaults) > 1
            else f"{fmt(rtf)}x"
        )
        floor_rtf = s.get("floor_rtf")
        lines.append(
            f"| full loop RTF, {scenario} | {figure} (steal {pct(s.get('cpu_steal_fraction'))}) | {fmt(floor_rtf)}x (one process) | "
            f"{fmt(rtf / floor_rtf if rtf and floor_rtf else None)} | {target} |"
        )
        echo = loop.get(f"sim_step_{scenario}", {}).get("ticks_per_s")
        if echo and rtf:
            # Both scenarios run at 1 kHz: the echo loop's ticks per second / 1000 is its RTF.
            lines.append(
                f"| full loop RTF against its ceiling, {scenario}: the bridge with a controller that "
                f"costs nothing (echo peer, no recorder) | {fmt(rtf)}x | {fmt(echo / 1000.0)}x "
                f"(sim_node + echo) | {fmt(rtf / (echo / 1000.0))} | - |"
            )
        lines.append(
            f"| sensor-to-command latency at the bridge, {scenario} | median {fmt(s.get('latency_median_s'), 1e3, 3)} ms, "
            f"p99 {fmt(s.get('latency_p99_s'), 1e3, 3)} ms (recorded: median {fmt(s.get('recorded_latency_median_s'), 1e3, 3)} ms) | ping-pong median {fmt(loop.get('ping_pong', {}).get('median_s'), 1e3, 3)} ms | "
            f"{fmt(s.get('latency_ratio_to_ping_pong'))} | <= 1.5, p99 <= 2 ms |"
        )
        if s.get("latency_ratio_to_ping_pong_plus_compute"):
            floor_s = loop["ping_pong"]["median_s"] + s["compute_median_s"]
            lines.append(
                f"| the same latency against ping-pong + mic_node's compute, {scenario} | median "
                f"{fmt(s.get('latency_median_s'), 1e3, 3)} ms | {fmt(floor_s, 1e3, 3)} ms (ping-pong "
                f"{fmt(loop['ping_pong']['median_s'], 1e3, 3)} + compute median {fmt(s['compute_median_s'], 1e3, 3)}) | "
                f"{fmt(s['latency_ratio_to_ping_pong_plus_compute'])} | - |"
            )
        asleep = next(
            (r for r in step.get("rows", []) if "after 1 ms asleep" in r["floor"]["name"]), None
        )
        if scenario == "dual_arm_box" and asleep and s.get("compute_median_s"):
            # The tick inside the node: every tick of the loop starts after ~1 ms of other
            # work, so its floor is the Pinocchio calls timed after 1 ms asleep.
            floor_us = asleep["floor"]["median_us"]
            lines.append(
                f"| controller tick inside mic_node, {scenario} loop (tick start to the command's "
                f"publish, /mic/state compute_time_s) | median {fmt(s['compute_median_s'], 1e6, 1)} us | "
                f"{fmt(floor_us, digits=1)} us ({asleep['floor']['name']}, controller_step) | "
                f"{fmt(s['compute_median_s'] * 1e6 / floor_us)} | 3.0 |"
            )
        levers = [k for k in loop if k.startswith(f"loop_{scenario}_")]  # closed_loop.LEVERS
        for key in levers:
            b, lever = loop[key], key.removeprefix(f"loop_{scenario}_")
            reference = b.get("reference_rtf") or s.get(
                "rtf"
            )  # JSON from before the bracketing runs
            if b.get("rtf") and reference:
                which = (
                    "the runs just before and after" if b.get("reference_rtf") else "the first run"
                )
                lines.append(
                    f"| lever: {b.get('what', lever)}, {scenario} | {fmt(b.get('rtf'))}x (steal {pct(b.get('cpu_steal_fraction'))}), "
                    f"median {fmt(b.get('latency_median_s'), 1e3, 3)} ms, p99 {fmt(b.get('latency_p99_s'), 1e3, 3)} ms | "
                    f"{fmt(reference)}x with mic_run's defaults ({which}) | {fmt(reference / b['rtf'])} (default / this) | "
                    "kept while > 1 |"
                )
    rt = loop.get("realtime")
    if rt and "jitter_s" in rt:
        j = rt["jitter_s"]
        lines.append(
            f"| real-time mode, dual_arm_box, normal scheduling | {rt['ticks_late']} of {rt['ticks']} ticks late "
            f"({fmt(100 * rt['late_fraction'])} %), tick jitter p99 {fmt(j.get('p99'), 1e3, 3)} ms, "
            f"max {fmt(j.get('max'), 1e3)} ms (steal {pct(rt.get('cpu_steal_fraction'))}) | - | - | <= 1 % late, p99 <= 1 ms |"
        )
        off = loop.get("realtime_unplaced", {})
        if off.get("ticks"):
            lines.append(
                f"| lever: {off.get('what')}, real-time mode | {off.get('ticks_late')} of {off['ticks']} ticks late "
                f"({fmt(100 * (off.get('late_fraction') or 0.0))} %, steal {pct(off.get('cpu_steal_fraction'))}) | {fmt(100 * rt['late_fraction'])} % with mic_run's "
                f"placement | - | kept while fewer late |"
            )
        lat = rt.get("sensor_to_command_s", {})
        lines.append(
            f"| real-time mode: ticks mic_node answered, sensor-to-command at the bridge | "
            f"{rt.get('commands_recorded')} of {rt['ticks']}; median {fmt(lat.get('p50'), 1e3, 3)} ms, "
            f"p99 {fmt(lat.get('p99'), 1e3, 3)} ms | - | - | every tick |"
        )
        lines.append(
            f"| recorder, real-time mode | {rt.get('joint_states_recorded')} /joint_states recorded of "
            f"{rt['ticks']} ticks, {rt.get('missed_ticks')} missed | - | - | none lost |"
        )
        lines.append(
            "| resident memory growth over the real-time run (normal scheduling) | "
            + ", ".join(f"{n} {g:+.1f} MB" for n, g in rt.get("rss_growth_mb", {}).items())
            + " | - | - | < 20 MB |"
        )
    histograms = (
        [("normal scheduling", loop["realtime"]["histogram_ms"])]
        if "histogram_ms" in loop.get("realtime", {})
        else []
    )
    if histograms:
        lines += ["", "Real-time tick jitter |period - 1 ms|, ticks per bin:", ""]
        lines.append("| bin | " + " | ".join(label for label, _ in histograms) + " |")
        lines.append("|---|" + "---|" * len(histograms))
        edges = histograms[0][1]["edges"]
        for k in range(len(edges) - 1):
            lo, hi = edges[k], edges[k + 1]
            span = f"{lo:g}-{hi:g} ms" if hi is not None else f">= {lo:g} ms"
            lines.append(
                f"| {span} | " + " | ".join(str(h["counts"][k]) for _, h in histograms) + " |"
            )
    if total_s is not None:
        lines += ["", f"Total benchmark time: {total_s:.0f} s."]
    summary = RESULTS / "summary.md"
    summary.write_text("\n".join(lines) + "\n")
    print("\n" + "\n".join(lines))
    print(f"\nwrote {summary} and {RESULTS}/*.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
