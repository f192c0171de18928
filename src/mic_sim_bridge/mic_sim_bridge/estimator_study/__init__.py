"""The contact-force estimators under sensor noise, closed in one process on dual_arm_box with
MIC: per estimator (exact, fd1, fd2, fd3, observer, desired, commanded), with and without a
low-pass filter, x noise level x object mass error; writes the study's page, plot and data.

    python -m mic_sim_bridge.estimator_study --out docs/

writes ``estimator_study.md``, ``img/estimator_study.png`` and ``estimator_study.json`` into
``--out``. Every run is :func:`mic_sim_bridge.inprocess.run` (the plant and the controller code
of sim_node + mic_node in one process, no DDS, the world scenario's sensor noise on every
measurement, seeded: a run is repeatable bit for bit), one after the other on one core.

A module, not a script under docs/: it is installed with the package (``python -m`` from any
folder, like ``mic_controller.case_study``), its definitions (the noise levels, the metrics,
the verdict) are importable by the tests that hold :mod:`mic_controller.rules.estimator_policy`
to the study, and ruff and mypy see it.
"""

from __future__ import annotations

from mic_sim_bridge.estimator_study.command_line import main
from mic_sim_bridge.estimator_study.page import (
    _f,
    _pct,
    conclusions,
    find,
    json_text,
    load_runs,
    page,
    plot,
    policy_table,
    save_runs,
    table,
)
from mic_sim_bridge.estimator_study.policy import (
    CUTOFF_POINTS,
    GAIN_POINTS,
    INF,
    RATE_POINTS,
    Band,
    _estimator_rows,
    _gaps,
    _rate_band,
    _refused_in,
    _runs,
    middle_verdicts,
    policy_disagreements,
    policy_rows,
    policy_source,
    summary,
)
from mic_sim_bridge.estimator_study.runs import (
    ESTIMATORS,
    FILTERS_HZ,
    IMPACT_S,
    LAW,
    MASS_ERRORS,
    MIDDLE_NOISE,
    NOISE_LEVELS,
    NOISE_UNITS,
    OBSERVER_GAIN,
    PHYSICS_STEP_S,
    PP_BOUND_N,
    RATE_HZ,
    SCENARIO,
    SWEEP_FILTERS_HZ,
    SWEEP_OBSERVER_GAINS,
    SWEEP_RATES_HZ,
    TAIL_FRACTION,
    TARGET_OBSERVER_RMS_N,
    TRACED,
    Case,
    Outcome,
    _num,
    evaluate,
    grid_cases,
    run_all,
    sweep_cases,
    traced,
)

__all__ = [
    "CUTOFF_POINTS",
    "ESTIMATORS",
    "FILTERS_HZ",
    "GAIN_POINTS",
    "IMPACT_S",
    "INF",
    "LAW",
    "MASS_ERRORS",
    "MIDDLE_NOISE",
    "NOISE_LEVELS",
    "NOISE_UNITS",
    "OBSERVER_GAIN",
    "PHYSICS_STEP_S",
    "PP_BOUND_N",
    "RATE_HZ",
    "RATE_POINTS",
    "SCENARIO",
    "SWEEP_FILTERS_HZ",
    "SWEEP_OBSERVER_GAINS",
    "SWEEP_RATES_HZ",
    "TAIL_FRACTION",
    "TARGET_OBSERVER_RMS_N",
    "TRACED",
    "Band",
    "Case",
    "Outcome",
    "_estimator_rows",
    "_f",
    "_gaps",
    "_num",
    "_pct",
    "_rate_band",
    "_refused_in",
    "_runs",
    "conclusions",
    "evaluate",
    "find",
    "grid_cases",
    "json_text",
    "load_runs",
    "main",
    "middle_verdicts",
    "page",
    "plot",
    "policy_disagreements",
    "policy_rows",
    "policy_source",
    "policy_table",
    "run_all",
    "save_runs",
    "summary",
    "sweep_cases",
    "table",
    "traced",
]
