"""The paper's case study (Moosavian & Papadopoulos 1998, Sec. IV), closed with the core's laws.

A 1-DOF arm pushes a flexibly held object against a wall (Fig. 1 of the paper); the core's
MIC / OIC / impedance laws close the loop at 1 kHz, and the run is measured as the paper
reports it (Fig. 4) and analysed as a linear system (the sums of the roots of Sec. IV).

- :mod:`~mic_controller.case_study.plant`: the three-mass chain, the wall (Eq. 23), the
  actuator filter (Eq. 22), the state layout ``X1 .. FDOT``;
- :mod:`~mic_controller.case_study.study`: one simulation's parameters (law, gains, timing);
- :mod:`~mic_controller.case_study.propagation`: exact integration over a control period
  (matrix exponential, contact switches located), and scipy's Radau as a check;
- :mod:`~mic_controller.case_study.controller`: the core's controller and what it measures;
- :mod:`~mic_controller.case_study.simulation`: the closed loop, :func:`simulate` -> :class:`Run`;
- :mod:`~mic_controller.case_study.metrics`: what is reported of a run (the ``--json`` keys);
- :mod:`~mic_controller.case_study.linear`: the closed loop linearized, its roots and their sums;
- :mod:`~mic_controller.case_study.plots`: the Fig. 4 layout and the estimators' plot;
- :mod:`~mic_controller.case_study.command_line`: the command line.

Run ``python -m mic_controller.case_study --help``.
"""

from __future__ import annotations

from mic_controller.case_study.command_line import OBSERVED_MODES, main, parser, study_from_args
from mic_controller.case_study.controller import (
    EE_FRAME,
    GRASP_R_COM_TO_EE,
    OBJECT_INERTIA,
    URDF_NAME,
    arm_model,
    build_controller,
    controller_input,
    default_urdf_path,
    trajectory,
)
from mic_controller.case_study.linear import (
    ComplexArray,
    LinearModel,
    analysis_summary,
    controller_gain,
    derived_sum_of_roots,
    linearize,
    paper_sum_of_roots_mic,
    paper_sum_of_roots_oic,
)
from mic_controller.case_study.metrics import (
    MIN_CROSSINGS,
    OSCILLATION_THRESHOLD_N,
    SATURATION_LIMIT,
    Metrics,
    dominant_frequency,
    metrics,
)
from mic_controller.case_study.plant import (
    FDOT,
    N_EXT,
    N_STATE,
    ONE,
    V1,
    V2,
    V3,
    X1,
    X2,
    X3,
    F,
    Plant,
    U,
    contact_force,
    extended_matrix,
    plant_derivative,
    sensor_force,
)
from mic_controller.case_study.plots import plot_estimates, plot_runs
from mic_controller.case_study.propagation import (
    MAX_SWITCHES_PER_STEP,
    ExactPropagator,
    Integrator,
    RadauPropagator,
    expm_taylor,
)
from mic_controller.case_study.simulation import (
    DEFLECTION_LIMIT_M,
    DIVERGENCE_LIMIT_M,
    Run,
    simulate,
)
from mic_controller.case_study.study import CaseStudy, Encoder, Gains

__all__ = [
    "DEFLECTION_LIMIT_M",
    "DIVERGENCE_LIMIT_M",
    "EE_FRAME",
    "FDOT",
    "GRASP_R_COM_TO_EE",
    "MAX_SWITCHES_PER_STEP",
    "MIN_CROSSINGS",
    "N_EXT",
    "N_STATE",
    "OBJECT_INERTIA",
    "OBSERVED_MODES",
    "ONE",
    "OSCILLATION_THRESHOLD_N",
    "SATURATION_LIMIT",
    "URDF_NAME",
    "V1",
    "V2",
    "V3",
    "X1",
    "X2",
    "X3",
    "CaseStudy",
    "ComplexArray",
    "Encoder",
    "ExactPropagator",
    "F",
    "Gains",
    "Integrator",
    "LinearModel",
    "Metrics",
    "Plant",
    "RadauPropagator",
    "Run",
    "U",
    "analysis_summary",
    "arm_model",
    "build_controller",
    "contact_force",
    "controller_gain",
    "controller_input",
    "default_urdf_path",
    "derived_sum_of_roots",
    "dominant_frequency",
    "expm_taylor",
    "extended_matrix",
    "linearize",
    "main",
    "metrics",
    "paper_sum_of_roots_mic",
    "paper_sum_of_roots_oic",
    "parser",
    "plant_derivative",
    "plot_estimates",
    "plot_runs",
    "sensor_force",
    "simulate",
    "study_from_args",
    "trajectory",
]
