"""`make soak`: a long lockstep run of dual_arm_box through the whole stack (sim_node, mic_node,
mic_record via mic_run), with the resident memory of each process sampled every second.

    python bench/soak.py [--seconds 600] [--json bench/results/soak.json]

Reports: memory growth per process (after the first seconds of warm-up), ticks recorded against
ticks simulated, missed ticks, sensor-to-command latency. It asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import pct
from closed_loop import mic_run, sim_report


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=600.0, help="sim time [s]")
    parser.add_argument("--scenario", default="dual_arm_box")
    parser.add_argument("--law", default="mic")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = mic_run(args.scenario, args.seconds, Path(tmp) / "soak", "--law", args.law)
        rtf, metrics, rss = run.rtf, run.metrics, run.rss
        bridge = sim_report(Path(tmp) / "soak").get("sensor_to_command_s", {})
    warm = 5  # samples (s) of start-up before the baseline
    growth = {n: (v[-1] - v[min(warm, len(v) - 1)]) / 1024 for n, v in rss.items() if v}
    ticks = round(args.seconds * 1000)
    timing = metrics.get("timing", {})
    recorded = metrics.get("messages", {}).get("/joint_states", 0)
    commands = metrics.get("messages", {}).get("/mic/effort_command", 0)
    result = {
        "scenario": args.scenario,
        "sim_seconds": args.seconds,
        "rtf": rtf,
        "cpu_steal_fraction": run.steal,
        "rss_growth_mb": growth,
        "rss_mb_end": {n: v[-1] / 1024 for n, v in rss.items() if v},
        "ticks": ticks,
        "joint_states_recorded": recorded,
        "effort_commands_recorded": commands,
        "sensor_to_command_at_the_bridge_s": bridge,
        "missed_ticks": timing.get("missed_ticks"),
        "latency_s": timing.get("latency_s"),
        "latency_first_tenth_s": timing.get("latency_first_tenth_s"),
        "latency_last_tenth_s": timing.get("latency_last_tenth_s"),
    }
    print(
        f"soak: {args.scenario}/{args.law}, {args.seconds:g} s sim at {rtf:.2f}x real time "
        f"(CPU time stolen by the hypervisor meanwhile: {pct(run.steal)})"
    )
    print(
        "  resident memory growth [MB]: "
        + ", ".join(f"{n} {g:+.1f}" for n, g in growth.items())
        + " (target < 20 each)"
    )
    print(
        f"  /joint_states recorded {recorded} for {ticks} ticks (+ re-publications of tick 0); missed ticks {timing.get('missed_ticks')}; "
        f"/mic/effort_command recorded {commands}"
    )
    if bridge.get("count"):
        print(
            f"  sensor-to-command at the bridge: median {1e3 * bridge['p50']:.3f} ms, p99 {1e3 * bridge['p99']:.3f} ms, "
            f"max {1e3 * bridge['max']:.1f} ms over {bridge['count']} ticks"
        )
    latency = timing.get("latency_s") or {}
    if latency:
        print(
            f"  sensor-to-command latency median {1e3 * latency['median']:.2f} ms, p99 {1e3 * latency['p99']:.2f} ms, max {1e3 * latency['max']:.1f} ms"
        )
    first, last = timing.get("latency_first_tenth_s"), timing.get("latency_last_tenth_s")
    if first and last:
        print(
            f"  latency over the run: first tenth median {1e3 * first['median']:.2f} ms / p99 "
            f"{1e3 * first['p99']:.2f} ms, last tenth median {1e3 * last['median']:.2f} ms / p99 "
            f"{1e3 * last['p99']:.2f} ms"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
