"""The suite's demo (``make demo``): both scenarios with MIC and with OIC, recorded and compared.

    python -m mic_sim_bridge.demo [--out runs] [--scenarios paper_1dof dual_arm_box] [--laws mic oic]

Runs ``mic_run`` for every (scenario, law), then ``mic_analyze`` over all runs, and writes into
``--out``: one folder per run (MCAP, logs, metrics), ``comparison.md`` and ``comparison.json``
(the runs side by side) and ``plots/`` (PNG). Prints the comparison table.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from mic_sim_bridge.mic_run import RunError, executable


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="mic_demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument("--scenarios", nargs="+", default=["paper_1dof", "dual_arm_box"])
    parser.add_argument("--laws", nargs="+", default=["mic", "oic"])
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    try:
        run_exe, analyze_exe = (
            executable("mic_sim_bridge", "mic_run"),
            executable("mic_controller", "mic_analyze"),
        )
    except RunError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 1
    recordings = []
    for scenario in args.scenarios:
        for law in args.laws:
            print(f"\n=== {scenario} / {law}", flush=True)
            result = subprocess.run(
                [str(run_exe), "--scenario", scenario, "--law", law, "--out", str(args.out)],
                check=False,
            )
            if result.returncode != 0:
                print(
                    f"demo: the {scenario}/{law} run failed (status {result.returncode}); see its logs in {args.out}",
                    file=sys.stderr,
                )
                return result.returncode
            recordings.append(args.out / f"{scenario}_{law}" / f"{scenario}_{law}.mcap")
    print("\n=== comparison", flush=True)
    table = args.out / "comparison.md"
    analysis = subprocess.run(
        [
            str(analyze_exe),
            *map(str, recordings),
            "--markdown",
            str(table),
            "--plot",
            str(args.out / "plots"),
        ],
        check=False,
    )
    if analysis.returncode != 0:
        return analysis.returncode
    with (args.out / "comparison.json").open("w") as handle:
        subprocess.run(
            [str(analyze_exe), *map(str, recordings), "--json"], stdout=handle, check=True
        )
    print(
        f"\ndemo: {len(recordings)} runs in {time.monotonic() - started:.0f} s; table {table}, "
        f"JSON {args.out / 'comparison.json'}, plots {args.out / 'plots'}/"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
