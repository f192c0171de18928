"""PNG plots of analysed runs (matplotlib, Agg backend).

- :func:`plot_fig4`: the paper's Fig. 4 layout for 1-DOF runs, one column per run:
  (a) object tracking error x3_des - x3 [m], (b) applied actuator force F1 [N], (c) contact
  force f_c [N], same scale per row across the columns;
- :func:`plot_overview`: a 3-D run against time: object position and orientation error,
  contact force, internal force per arm, commanded efforts.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mic_controller.analysis.accumulators import RunResult

_FONT = 10


def _pyplot() -> Any:
    import matplotlib  # noqa: PLC0415 - only when plots are asked for

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    plt.rcParams.update(
        {"font.size": _FONT, "axes.titlesize": _FONT + 1, "legend.fontsize": _FONT - 1}
    )
    return plt


def _title(result: RunResult) -> str:
    rep = result.report
    law = (rep.get("law") or "?").upper()
    return f"{result.path.name}\n{law}, estimator {rep.get('estimator') or '?'}"


def _shade_window(ax: Any, result: RunResult) -> None:
    a, b = result.report["window_s"]
    ax.axvspan(a, b, color="0.85", alpha=0.5, lw=0, label=f"oscillation window {a:g}-{b:g} s")


def _style(k: int, label: str, arms: Sequence[str]) -> dict[str, Any]:
    """Colour by joint index within its arm, line style by arm (14 joints stay apart)."""
    arm = next((i for i, a in enumerate(arms) if label.startswith(f"{a}_")), None)
    if arm is None or len(arms) < 2:
        return {"color": f"C{k % 10}"}
    per_arm = 7
    return {"color": f"C{k % per_arm}", "ls": ("-", "--", ":", "-.")[arm % 4]}


def plot_fig4(results: Sequence[RunResult], path: Path) -> None:
    """Fig. 4 of the paper for the 1-DOF runs ``results`` (one column each)."""
    plt = _pyplot()
    cols = len(results)
    fig, axes = plt.subplots(3, cols, figsize=(5.5 * cols, 8.5), sharex="col", squeeze=False)
    for c, result in enumerate(results):
        sig = result.signals
        series = [
            ("(a) tracking error x3_des - x3 [m]", sig.get("obj_pos_err"), 0),
            ("(b) applied force F1 [N]", sig.get("applied"), result.actuated_column),
            ("(c) contact force f_c [N]", sig.get("contact"), 0),
        ]
        for r, (label, s, column) in enumerate(series):
            ax = axes[r, c]
            if s is not None and not s.empty:
                t, y = s.trace()
                ax.plot(t, y[:, column], lw=1.0, color="C0")
            else:
                ax.text(0.5, 0.5, "not recorded", ha="center", va="center", transform=ax.transAxes)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        _shade_window(axes[2, c], result)
        axes[2, c].legend(loc="lower right", frameon=False)
        tc = result.report.get("t_contact_s")
        if tc is not None:
            axes[2, c].axvline(tc, color="0.4", ls=":", lw=1.0)
            axes[2, c].annotate(
                f"first contact {tc:.3f} s",
                (tc, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(6, -14),
                textcoords="offset points",
                fontsize=_FONT - 1,
                color="0.25",
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.85},
            )
        axes[0, c].set_title(_title(result))
        axes[2, c].set_xlabel("sim time [s]")
    for r in range(3):
        lo = min(ax.get_ylim()[0] for ax in axes[r])
        hi = max(ax.get_ylim()[1] for ax in axes[r])
        for ax in axes[r]:
            ax.set_ylim(lo, hi)
    fig.suptitle("Sec. IV case study, recorded runs (Fig. 4 layout)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_overview(result: RunResult, path: Path) -> None:
    """Object pose error, contact force, internal force and efforts of one run against time."""
    plt = _pyplot()
    sig = result.signals
    fig, axes = plt.subplots(5, 1, figsize=(10.0, 13.0), sharex=True)
    rows: list[tuple[str, str | None, str]] = [
        ("object position error [m]", "obj_pos_err", "e"),
        ("object orientation error [rad]", "obj_ori_err", "r"),
        ("contact force (ground truth) [N]", "contact", "f"),
        ("internal force |f_int| [N]", "internal", ""),
        ("commanded effort [N m]", "effort", ""),
    ]
    for ax, (label, key, _prefix) in zip(axes, rows, strict=True):
        s = sig.get(key) if key else None
        if key == "contact":
            _shade_window(ax, result)
        if s is None or s.empty:
            ax.text(0.5, 0.5, "not recorded", ha="center", va="center", transform=ax.transAxes)
        else:
            t, y = s.trace()
            for k, name in enumerate(s.labels):
                ax.plot(t, y[:, k], lw=0.9, label=name, **_style(k, name, result.arm_names))
            if key == "contact":
                ax.plot(t, np.linalg.norm(y, axis=1), lw=1.2, color="k", ls="--", label="|f_c|")
            ncol = 1 if len(s.labels) <= 4 else 2
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=ncol, frameon=False)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(
            axis="y", useOffset=False
        )  # a constant 10 N reads "10", not "1e-11+1e1"
        low, high = ax.get_ylim()
        if high - low < 1e-6 * max(1.0, abs(high)):  # a constant signal: show it with some room
            ax.set_ylim(low - max(1.0, 0.1 * abs(low)), high + max(1.0, 0.1 * abs(high)))
    tc = result.report.get("contact", {}).get("t_contact_s")
    if tc is not None:
        axes[2].axvline(tc, color="0.4", ls=":", lw=1.0)
    axes[-1].set_xlabel("sim time [s]")
    rep = result.report
    fig.suptitle(
        f"{result.path.name}: {rep.get('scenario') or 'run'}, "
        f"{(rep.get('law') or '?').upper()}, estimator {rep.get('estimator') or '?'}"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_plots(results: Sequence[RunResult], out_dir: Path) -> list[Path]:
    """Every plot of ``results`` into ``out_dir``; the files written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for result in results:
        stem = result.path.stem
        if result.one_dof:
            path = out_dir / f"{stem}_fig4.png"
            plot_fig4([result], path)
        else:
            path = out_dir / f"{stem}_overview.png"
            plot_overview(result, path)
        written.append(path)
    one_dof = [r for r in results if r.one_dof]
    if len(one_dof) > 1:
        path = out_dir / "fig4_comparison.png"
        plot_fig4(one_dof, path)
        written.append(path)
    return written
