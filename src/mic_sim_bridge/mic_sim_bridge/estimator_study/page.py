"""The study's page (Markdown), plot and saved runs."""

from __future__ import annotations

import json
import pickle
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from mic_controller.rules import estimator_policy
from mic_sim_bridge.estimator_study.policy import (
    GAIN_POINTS,
    INF,
    RATE_POINTS,
    middle_verdicts,
    policy_disagreements,
)
from mic_sim_bridge.estimator_study.runs import (
    ESTIMATORS,
    IMPACT_S,
    MIDDLE_NOISE,
    NOISE_LEVELS,
    NOISE_UNITS,
    OBSERVER_GAIN,
    PP_BOUND_N,
    RATE_HZ,
    SWEEP_FILTERS_HZ,
    SWEEP_OBSERVER_GAINS,
    SWEEP_RATES_HZ,
    TARGET_OBSERVER_RMS_N,
    Case,
    Outcome,
    _f,
    _pct,
)

# ----------------------------------------------------------------------------- the page


def find(
    outcomes: Sequence[Outcome],
    estimator: str,
    filter_hz: float | None = None,
    noise: str = "middle",
    mass_error: float = 0.0,
    **kw: Any,
) -> Outcome:
    for o in outcomes:
        c = o.case
        if (c.estimator, c.filter_hz, c.noise, c.mass_error) == (
            estimator,
            filter_hz,
            noise,
            mass_error,
        ) and all(getattr(c, k) == v for k, v in kw.items()):
            return o
    raise KeyError((estimator, filter_hz, noise, mass_error, kw))


def table(outcomes: Sequence[Outcome]) -> list[str]:
    head = (
        "| estimator | filter | rate, K_O | noise | mass error | t contact [s] | "
        "error RMS, contact [N] | error RMS, impact [N] | error max, impact [N] | "
        "f_c p-p, last 30 % [N] | osc. [Hz] | contacts, last 30 % | saturated ticks | verdict |"
    )
    lines = [head, "|" + "---|" * 14]
    for o in outcomes:
        c = o.case
        gain = f", K_O {c.observer_gain:g}" if c.estimator == "observer" else ""
        verdict = "**bounded**" if o.bounded else "unbounded"
        if o.failed:
            verdict += f" (stopped: {o.failed.splitlines()[0][:60]})"
        lines.append(
            f"| {c.estimator} | {'-' if c.filter_hz is None else f'{c.filter_hz:g} Hz'} | "
            f"{c.rate_hz:g} Hz{gain} | {c.noise} | {_pct(c.mass_error)} | "
            f"{_f(o.t_contact_s, 3)} | {_f(o.error_rms_n)} | {_f(o.impact_rms_n)} | "
            f"{_f(o.impact_max_n)} | {_f(o.pp_n)} | {_f(o.osc_hz, 1)} | {o.contacts_in_tail} | "
            f"{o.saturated} | {verdict} |"
        )
    return lines


def policy_table() -> list[str]:
    def gain(row: estimator_policy.Row) -> str:
        if row.estimator != "observer":
            return "-"
        return estimator_policy.band_text(row.observer_gain, "1/s", strict=not row.allowed)

    return [
        "| estimator | filter cutoff | control rate | observer gain K_O | allowed | why |",
        "|---|---|---|---|---|---|",
    ] + [
        f"| {row.estimator} | "
        f"{estimator_policy.band_text(row.filter_hz, 'Hz', 'none', strict=not row.allowed)} | "
        f"{estimator_policy.rate_text(row.rate_hz)} | {gain(row)} | "
        f"{'yes' if row.allowed else '**no**'} | {row.reason} |"
        for row in estimator_policy.TABLE
    ]


def conclusions(outcomes: Sequence[Outcome]) -> list[str]:
    """The page's conclusions, from the figures."""

    def at(est: str, f: float | None = None, noise: str = "middle", **kw: Any) -> Outcome:
        return find(outcomes, est, f, noise, **kw)

    obs, fd1, fd2, fd3 = at("observer"), at("fd1"), at("fd2"), at("fd3")
    verdicts = middle_verdicts(outcomes)
    nominal = {
        k: ok
        for k, ok in verdicts.items()
        if k.rate_hz == RATE_HZ and k.observer_gain == OBSERVER_GAIN
    }

    def listed(ok: bool) -> str:
        parts = []
        for est in ESTIMATORS:
            cutoffs = sorted(
                (INF if k.filter_hz is None else k.filter_hz)
                for k, good in nominal.items()
                if k.estimator == est and good == ok
            )
            if cutoffs:
                text = ", ".join("no filter" if f == INF else f"{f:g} Hz" for f in cutoffs)
                parts.append(f"{est} ({text})")
        return "; ".join(parts)

    met = (obs.error_rms_n or INF) <= TARGET_OBSERVER_RMS_N
    levels = list(NOISE_LEVELS)
    twenty = {e: at(e, 20.0) for e in ESTIMATORS if e != "exact"}
    ringing = [e for e in ("fd1", "fd2", "fd3") if not twenty[e].bounded]
    split = sorted(
        estimator_policy.describe(
            estimator_policy.Config(
                o.case.estimator, o.case.filter_hz, o.case.rate_hz, o.case.observer_gain
            )
        )
        + f" (bounded only {'with' if o.bounded else 'without'} the mass error)"
        for o in outcomes
        if o.case.noise == "middle"
        and o.case.mass_error == 0.0
        and o.bounded
        != find(
            outcomes,
            o.case.estimator,
            o.case.filter_hz,
            "middle",
            0.3,
            rate_hz=o.case.rate_hz,
            observer_gain=o.case.observer_gain,
        ).bounded
    )
    gains = {g: at("observer", observer_gain=g) for g in GAIN_POINTS}
    rates = {r: {e: at(e, rate_hz=r) for e in ("fd1", "observer")} for r in RATE_POINTS}
    heavy = {e: at(e, mass_error=0.3) for e in ("fd1", "observer")}
    bias = 0.3 * 2.0 * 9.81
    disagreements = policy_disagreements(verdicts)
    return [
        f"- **The observer {'meets' if met else 'misses'} the target**: at the middle noise "
        "level its estimate "
        f"error is {_f(obs.error_rms_n)} N RMS over the contact phase against the target's "
        f"{TARGET_OBSERVER_RMS_N:g} N (fd1: {_f(fd1.error_rms_n)} N, fd3: "
        f"{_f(fd3.error_rms_n)} N), with {_f(obs.pp_n)} N peak-to-peak in the last 30 % and no "
        f"saturated tick. At the impact it is {_f(obs.impact_rms_n)} N RMS "
        f"({_f(obs.impact_max_n)} N at most) against fd1's {_f(fd1.impact_rms_n)} N: the "
        f"observer lags the rising force by 1 / K_O = {1e3 / OBSERVER_GAIN:g} ms where fd1 is "
        f"noisy (at half the noise fd1 does better there, {_f(at('fd1', noise='half').impact_rms_n)} "
        f"N against {_f(at('observer', noise='half').impact_rms_n)} N). fd1's error is in "
        f"proportion to the noise ({', '.join(_f(at('fd1', noise=n).error_rms_n) for n in levels)} "
        "N at half, middle and double), the observer's less so "
        f"({', '.join(_f(at('observer', noise=n).error_rms_n) for n in levels)} N: part of it "
        "is the lag, which the noise does not change).",
        f"- **fd2 is unbounded without a filter**: {fd2.saturated} of {fd2.ticks} ticks "
        f"saturated at the middle level, estimate error {_f(fd2.error_rms_n)} N RMS. The second "
        "difference of a position with 1e-4 m of noise at 1 kHz has sqrt(6) x 1e-4 / 1e-6 = "
        "245 m/s^2 of noise, 490 N per axis on the 2 kg box, 850 N over the three: what is "
        f"measured. At 500 Hz it is a quarter ({_f(at('fd2', rate_hz=500.0).error_rms_n)} N) and "
        f"still saturates ({at('fd2', rate_hz=500.0).saturated} ticks); at 2 kHz "
        f"{at('fd2', rate_hz=2000.0).saturated} of {at('fd2', rate_hz=2000.0).ticks} ticks "
        "saturate.",
        "- **A low-pass filter on the estimate puts its lag into the contact loop.** With a "
        f"20 Hz filter no estimator is bounded: {', '.join(ringing)} ring at "
        f"{twenty['fd1'].osc_hz or 0:.0f} Hz with {_f(twenty['fd1'].pp_n)} N peak-to-peak "
        f"({twenty['fd1'].contacts_in_tail} separate contacts in the last 30 %, as issue 26 "
        f"saw with fd2), the observer at {twenty['observer'].osc_hz or 0:.0f} Hz with "
        f"{_f(twenty['observer'].pp_n)} N; desired and commanded saturate "
        f"({twenty['desired'].saturated} and {twenty['commanded'].saturated} ticks). At 50 Hz, "
        "2.5x above the contact's 17-22 Hz mode, fd1 and fd3 are bounded and have the "
        f"smallest errors of all ({_f(at('fd1', 50.0).error_rms_n)} and "
        f"{_f(at('fd3', 50.0).error_rms_n)} N RMS; at the impact "
        f"{_f(at('fd1', 50.0).impact_rms_n)} and {_f(at('fd3', 50.0).impact_rms_n)} N, the "
        "filter's lag); the observer is not: its own lag (a first-order 32 Hz) and the "
        f"filter's make it ring at {at('observer', 50.0).osc_hz or 0:.0f} Hz "
        f"({_f(at('observer', 50.0).pp_n)} N); at 100 Hz it is bounded again "
        f"({_f(at('observer', 100.0).pp_n)} N). fd2 filtered at 50 or 100 Hz passes the "
        f"bound ({_f(at('fd2', 50.0).pp_n)} and {_f(at('fd2', 100.0).pp_n)} N) with an "
        f"estimate that is no use ({_f(at('fd2', 50.0).error_rms_n)} and "
        f"{_f(at('fd2', 100.0).error_rms_n)} N RMS), and by a margin of two: at double the "
        f"noise it is {_f(at('fd2', 50.0, 'double').pp_n)} N. commanded saturates with any "
        "filter (its estimate feeds the next commanded acceleration, through the filter).",
        "- **The observer's gain**: K_O = "
        + ", ".join(
            f"{g:g}: {_f(o.error_rms_n)} N RMS, {_f(o.pp_n)} N p-p" for g, o in gains.items()
        )
        + f". Below 150 1/s it rings ({gains[100.0].osc_hz or 0:.0f} Hz at K_O 100): its lag "
        "is then too close to the contact's mode. Above, velocity noise grows with K_O, and "
        "K_O = 1000 at 1 kHz (K_O dt = 1) is fd1's difference, of the momentum, to the "
        f"figure. The default, {OBSERVER_GAIN:g}, is near the error's minimum, with a "
        "margin from the ringing below.",
        "- **The rate**: the noise of the differences grows with it (fd1 "
        + ", ".join(f"{_f(rates[r]['fd1'].error_rms_n)} N" for r in RATE_POINTS)
        + " at "
        + ", ".join(f"{r:g}" for r in RATE_POINTS)
        + " Hz), the observer's does not ("
        + ", ".join(f"{_f(rates[r]['observer'].error_rms_n)} N" for r in RATE_POINTS)
        + "): its bandwidth is K_O, not the sample rate.",
        f"- **A heavier box than the model** (+30 %: 2.6 kg against 2.0 kg) biases every "
        f"estimate but `exact` by the unmodelled weight, 0.6 kg x 9.81 = {bias:.1f} N: the "
        f"observer's error is {_f(heavy['observer'].error_rms_n)} N RMS, fd1's "
        f"{_f(heavy['fd1'].error_rms_n)} N (the bias and fd1's noise add in quadrature). The "
        "bias is constant and the loop as damped: the verdicts are the same at both mass "
        "errors but for "
        + ("; ".join(split) if split else "none")
        + ". The rule takes a configuration as bounded only if it is at both.",
        "- `desired` and `commanded` stay bounded without a filter although they miss the "
        f"impact (there {_f(at('desired').impact_rms_n)} and "
        f"{_f(at('commanded').impact_rms_n)} N RMS): in the steady contact the box barely "
        "accelerates, so Eq. 21 is the wrist sensors' forces, which the noise enters at "
        f"0.5 N. At 500 Hz commanded saturates {at('commanded', rate_hz=500.0, mass_error=0.3).saturated} "
        "ticks with the mass error.",
        f"- **Bounded at the middle level, both mass errors** (1 kHz, K_O {OBSERVER_GAIN:g}; "
        f"the filter's cutoff in brackets): {listed(True)}. **Not bounded**, which mic_node "
        f"refuses unless `allow_unbounded_estimator: true`: {listed(False)}.",
        (
            "- **The code's table agrees with this study** "
            "(`mic_controller.rules.estimator_policy.TABLE`, below): every configuration run "
            "at the middle level is allowed if and only if it was bounded at both mass errors."
            if not disagreements
            else "- **The code's table disagrees with this study** on: "
            + "; ".join(disagreements)
            + ". Update `mic_controller/rules/estimator_policy.py` from `--policy`."
        ),
        "- **The demo** (`dual_arm_box`, `dual_arm_box_stiff`) now runs with the middle noise "
        "level and the observer; `paper_1dof` keeps `exact`, as the paper's simulations do.",
    ]


def page(outcomes: Sequence[Outcome], wall_s: float, command: str) -> str:
    grid = [o for o in outcomes if o.case.part == "grid"]
    sweep = [o for o in outcomes if o.case.part == "sweep"]
    noise = ", ".join(f"`{k}` {v:g} {NOISE_UNITS[k]}" for k, v in MIDDLE_NOISE.items())
    runs = len(outcomes)
    return "\n".join(
        [
            "# The contact-force estimators under sensor noise (dual_arm_box, MIC)",
            "",
            "Issue 26, item 4. The controller needs the contact force on the object (Eq. 18-21), "
            "and no robot has the simulator's true one (`exact`): which of the estimators "
            "(`mic_controller.core.estimator`) keep MIC's contact bounded under the sensor noise "
            "a robot has, how close each estimate is, and what a wrong object mass in the "
            "model does. The verdicts decide which estimator configurations mic_node runs "
            "(`mic_controller/rules/estimator_policy.py`, below). Everything here is "
            "regenerated by",
            "",
            "```bash",
            "source tools/env.sh",
            command,
            "```",
            "",
            f"({runs} closed-loop runs of 6 s of sim time, one after the other on one core: "
            f"{wall_s / 60:.0f} min on this 2-core machine; a run with a filter falls back "
            "to the numpy tick). `--quick` prints the grid's middle noise level and writes "
            "nothing; `--policy` prints the table of the rule the runs imply, as Python; "
            "`--save FILE` keeps the runs and `--load FILE` writes the page from them again. "
            "Package: `src/mic_sim_bridge/mic_sim_bridge/estimator_study/`; the figures of "
            "every run are in `estimator_study.json` beside this page (the rule's test reads "
            "them).",
            "",
            "## What was run",
            "",
            "- **The loop**: `mic_sim_bridge.inprocess.run`, dual_arm_box (two iiwa carry a "
            "2 kg box through compliant, lightly damped grasps into a wall) with MIC, 6 s at "
            "1 kHz: the plant and the controller code of sim_node + mic_node in one process, "
            "the world scenario's sensor noise added to every measurement as sim_node adds "
            "it (`mic_sim_bridge.sensors.SensorNoise`, seed 7, drawn once per tick).",
            f"- **Noise levels** (standard deviations of the scenario's `sensors:` keys): the "
            f"middle one is issue 26's, {noise} (the twist's angular part: rad/s); half and "
            "double scale them all.",
            "- **Mass error**: 0, and +30 %: the world's box weighs 2.6 kg, the controller's "
            "model 2.0 kg (`--set world.object.mass=2.6`, the world view only).",
            f"- **Estimators**: {', '.join(ESTIMATORS)}, each without a filter and with a "
            "second-order Butterworth low-pass on the estimate at 20 Hz and 50 Hz (exact has "
            "none). 20 Hz is issue 26's try with fd2; 50 Hz lies above the contact's "
            "oscillation mode (17-22 Hz, where the unbounded configurations ring) by 2.5x, "
            "so that its lag there is small, and still removes most of the noise above it. The "
            f"observer with its default gain K_O = {OBSERVER_GAIN:g} 1/s.",
            "- **Sweeps** for the policy's bands, at the middle level and both mass errors: a "
            f"{', '.join(f'{x:g}' for x in SWEEP_FILTERS_HZ)} Hz filter; the observer's K_O = "
            f"{', '.join(f'{x:g}' for x in SWEEP_OBSERVER_GAINS)} 1/s; every estimator "
            f"unfiltered at {', '.join(f'{x:g}' for x in SWEEP_RATES_HZ)} Hz (the physics "
            "step kept at 0.5 ms, the noise per sample the same).",
            f"- {len(grid)} runs in the grid, {len(sweep)} in the sweeps.",
            "",
            "## Definitions",
            "",
            "- **First contact** t_c: the first tick at which the true contact force |f_c| "
            "(the simulator's, without noise) is above zero (`mic_analyze`'s `t_contact_s`).",
            "- **Estimate error**: |F_c_hat - f_c|, the norm of the force part (3 components, "
            "world frame) of the controller's estimate minus the true contact force, per tick. "
            "**Over the contact phase**: its RMS over every tick from t_c to the end of the run "
            "(in contact or not). **At the impact**: its RMS (and maximum) over the first "
            f"{IMPACT_S * 1e3:g} ms from t_c.",
            "- **Peak-to-peak**: max - min of |f_c| in the last 30 % of the run (4.2-6 s, "
            "`mic_analyze`'s window), with its dominant frequency when at least 1 N, and the "
            "contacts that begin in it (a bouncing box makes several).",
            "- **Saturated ticks**: ticks at which any joint effort was clipped to its limit.",
            f"- **Bounded**: no saturated tick and a peak-to-peak of at most {PP_BOUND_N:g} N. A "
            "configuration is allowed by mic_node if it is bounded at the middle noise level "
            "at both mass errors.",
            "",
            "## Results",
            "",
            "![The estimators under noise](img/estimator_study.png)",
            "",
            "Top: the estimate error over the contact phase and the closed-loop peak-to-peak, "
            "against the noise level (no mass error; the dashed lines are the 2 N target and "
            "bound). Bottom, at the middle level: the estimates at the impact, and the "
            "closed-loop contact force of a bounded and two unbounded configurations.",
            "",
            "## Conclusions",
            "",
            *conclusions(outcomes),
            "",
            "## The rule mic_node applies (`mic_controller.rules.estimator_policy`)",
            "",
            "A fixed table, not a guess about the world's noise (the controller cannot see "
            "`world:`): a configuration is (estimator, filter cutoff, the rate the estimator "
            "samples at, the observer's gain), and the first row whose bands hold it decides; "
            "one that no row holds was not studied and is refused. A band between two "
            "studied points is allowed only if both ends were bounded (the assumption: along "
            "a band the lag and the noise let through change monotonically, so the worst case "
            "lies at an end); rates are the studied ones, 1 % either side. `exact` is allowed "
            "everywhere: it is the simulator's truth, which no robot has. mic_node refuses a "
            "refused configuration at start with one line, such as",
            "",
            "    mic_node: parameter 'estimator': "
            + estimator_policy.refusal(
                estimator_policy.Config("fd2", None, RATE_HZ),
                estimator_policy.decide(estimator_policy.Config("fd2", None, RATE_HZ)),
            ),
            "",
            "unless `allow_unbounded_estimator: true` (mic_run: `--allow-unbounded-estimator`) "
            "lets it run, for a comparison; mic_node then logs why at start.",
            "",
            *policy_table(),
            "",
            "## Every run",
            "",
            *table(outcomes),
            "",
        ]
    )


# ----------------------------------------------------------------------------- the plot
def plot(outcomes: Sequence[Outcome], path: Path) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.ticker import NullFormatter  # noqa: PLC0415

    fig, axes = plt.subplots(2, 2, figsize=(13, 9))
    scales = list(NOISE_LEVELS.values())
    lines = [(e, None) for e in ESTIMATORS if e != "exact"] + [
        (e, 50.0) for e in ("fd1", "fd3", "observer")
    ]
    colors = dict(zip(ESTIMATORS, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    for est, f in lines:
        rows = [find(outcomes, est, f, n) for n in NOISE_LEVELS]
        style = "-o" if f is None else ":s"
        label = est if f is None else f"{est} @ {f:g} Hz"
        err = [o.error_rms_n if o.error_rms_n is not None else np.nan for o in rows]
        pp = [max(o.pp_n, 1e-3) if o.pp_n is not None else np.nan for o in rows]
        axes[0, 0].plot(scales, err, style, color=colors[est], label=label)
        axes[0, 1].plot(scales, pp, style, color=colors[est], label=label)
    for ax, ylabel, level in (
        (axes[0, 0], "estimate error, RMS over the contact phase [N]", TARGET_OBSERVER_RMS_N),
        (axes[0, 1], "|f_c| peak-to-peak, last 30 % [N]", PP_BOUND_N),
    ):
        ax.axhline(level, color="k", ls="--", lw=0.8)
        ax.set(xscale="log", yscale="log", xlabel="noise level (x the middle one)", ylabel=ylabel)
        ax.set_xticks(scales, [f"{s:g}" for s in scales])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=9, fontsize=8, bbox_to_anchor=(0.5, 0.965))
    axes[0, 0].set_title("estimate error (no mass error)")
    axes[0, 1].set_title("closed-loop contact force, last 30 % (no mass error)")
    exact = find(outcomes, "exact")
    if exact.trace and exact.t_contact_s is not None:
        t = np.asarray(exact.trace["t"])
        t0 = exact.t_contact_s
        near = (t >= t0 - 0.02) & (t <= t0 + 0.2)
        ax = axes[1, 0]
        ax.plot(t[near] - t0, np.asarray(exact.trace["force"])[near], "k", lw=2, label="true |f_c|")
        for est in ("fd1", "fd3", "observer"):
            o = find(outcomes, est)
            if o.trace and o.t_contact_s is not None:
                tt = np.asarray(o.trace["t"]) - o.t_contact_s
                m = (tt >= -0.02) & (tt <= 0.2)
                ax.plot(
                    tt[m],
                    np.asarray(o.trace["estimate"])[m],
                    color=colors[est],
                    lw=0.8,
                    label=f"|F_c_hat| {est}",
                )
        ax.axvspan(0.0, IMPACT_S, color="0.9")
        ax.set(
            xlabel="time from first contact [s]",
            ylabel="contact force [N]",
            title="the impact (middle noise; shaded: the 50 ms of the impact error)",
        )
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    ax = axes[1, 1]
    for est, f, color in (
        ("fd1", 20.0, "0.6"),
        ("fd2", None, colors["fd2"]),
        ("observer", None, colors["observer"]),
    ):
        o = find(outcomes, est, f)
        if o.trace:
            ax.plot(o.trace["t"], o.trace["force"], color=color, lw=0.8, label=o.case.label)
    ax.axvspan(0.7 * 6.0, 6.0, color="0.93")
    ax.set(
        xlabel="time [s]",
        ylabel="true |f_c| [N]",
        xlim=(1.5, 6.0),
        title="closed loop (middle noise; shaded: the last 30 %)",
    )
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.suptitle("dual_arm_box, MIC: contact-force estimators under sensor noise")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.95))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def save_runs(path: Path, outcomes: Sequence[Outcome], wall_s: float, when: str) -> None:
    """The runs (with their traces) as plain data, for :func:`load_runs`."""
    runs = [
        {**{k: v for k, v in vars(o).items() if k != "case"}, "case": asdict(o.case)}
        for o in outcomes
    ]
    path.write_bytes(pickle.dumps({"runs": runs, "wall_s": wall_s, "when": when}))


def load_runs(path: Path) -> tuple[list[Outcome], float, str]:
    data = pickle.loads(path.read_bytes())
    outcomes = [Outcome(**{**run, "case": Case(**run["case"])}) for run in data["runs"]]
    return outcomes, data["wall_s"], data["when"]


def json_text(records: dict[str, Any]) -> str:
    """``records`` as JSON, a run per line."""
    head = {k: v for k, v in records.items() if k != "runs"}
    text = json.dumps(head, indent=1)[:-2]
    runs = ",\n".join("  " + json.dumps(r) for r in records["runs"])
    return f'{text},\n "runs": [\n{runs}\n ]\n}}\n'
