"""``python -m mic_sim_bridge.estimator_study``: its command line."""

from __future__ import annotations

import json
import pickle
import sys
import time
from pathlib import Path

from mic_controller import exit_codes
from mic_controller.scenario import ScenarioError
from mic_sim_bridge.estimator_study.page import (
    json_text,
    load_runs,
    page,
    plot,
    save_runs,
    table,
)
from mic_sim_bridge.estimator_study.policy import (
    policy_rows,
    policy_source,
)
from mic_sim_bridge.estimator_study.runs import (
    IMPACT_S,
    LAW,
    MIDDLE_NOISE,
    NOISE_LEVELS,
    PP_BOUND_N,
    SCENARIO,
    Outcome,
    _f,
    _pct,
    grid_cases,
    run_all,
    sweep_cases,
)


# ----------------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    parser = exit_codes.UsageParser(prog="estimator_study", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs"), help="folder (default: docs/)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="the middle noise level of the grid only, printed; writes nothing",
    )
    parser.add_argument("--json", action="store_true", help="also print the figures as JSON")
    parser.add_argument(
        "--policy",
        action="store_true",
        help="print the table of mic_controller.rules.estimator_policy the runs imply",
    )
    parser.add_argument(
        "--save", type=Path, default=None, help="also keep the runs (traces too) in this file"
    )
    parser.add_argument(
        "--load",
        type=Path,
        default=None,
        help="write the page from the runs kept by --save instead of running them again",
    )
    args = parser.parse_args(argv)
    cases = grid_cases() + sweep_cases()
    if args.quick:
        cases = [c for c in cases if c.part == "grid" and c.noise == "middle"]

    def progress(k: int, o: Outcome) -> None:
        print(
            f"[{k + 1}/{len(cases)}] {o.case.label}, {o.case.noise}, mass {_pct(o.case.mass_error)}: "
            f"error {_f(o.error_rms_n)} N, p-p {_f(o.pp_n)} N, saturated {o.saturated}, "
            f"{'bounded' if o.bounded else 'unbounded'} ({o.wall_s:.1f} s)",
            file=sys.stderr,
            flush=True,
        )

    try:
        if args.load is not None:
            outcomes, wall, when = load_runs(args.load)
        else:
            start = time.perf_counter()
            outcomes = run_all(cases, progress)
            wall = time.perf_counter() - start
            when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    except KeyboardInterrupt:
        return exit_codes.INTERRUPTED
    except (OSError, pickle.UnpicklingError, KeyError, TypeError) as exc:
        print(f"estimator_study: --load {args.load}: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    except ScenarioError as exc:
        print(f"estimator_study: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    records = {
        "scenario": SCENARIO,
        "law": LAW,
        "middle_noise": MIDDLE_NOISE,
        "noise_levels": NOISE_LEVELS,
        "impact_s": IMPACT_S,
        "pp_bound_n": PP_BOUND_N,
        "wall_s": round(wall, 1),
        "runs": [o.record() for o in outcomes],
    }
    if args.json:
        print(json.dumps(records, indent=1))
    if args.policy:
        print(policy_source(policy_rows(outcomes)))
    if args.quick:
        print("\n".join(table(outcomes)))
        return exit_codes.OK
    command = "python -m mic_sim_bridge.estimator_study --out docs/"
    try:
        if args.save is not None:
            save_runs(args.save, outcomes, wall, when)
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "estimator_study.md").write_text(page(outcomes, wall, command))
        plot(outcomes, args.out / "img" / "estimator_study.png")
        (args.out / "estimator_study.json").write_text(json_text(records))
    except OSError as exc:
        print(f"estimator_study: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    print(
        f"estimator_study: {len(outcomes)} runs in {wall:.0f} s; wrote {args.out}/estimator_study.md, "
        f"{args.out}/img/estimator_study.png, {args.out}/estimator_study.json",
        file=sys.stderr,
    )
    return exit_codes.OK
