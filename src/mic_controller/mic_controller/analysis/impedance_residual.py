"""Does every body follow its designated impedance? The residual of Eq. 17, from a recording.

MIC imposes one designated impedance on the object and on every end-effector (paper Eq. 5,
14, 17; :mod:`mic_controller.core.laws`). This module measures, from a recorded run alone,
how well each one obeys it, per axis of the world frame (x, y, z, rx, ry, rz):

    object (Eq. 5):           r = M_des e'' + k_d e' + k_p e + F_c
    end-effector i (Eq. 15b): r = M~ e~'' + k~_d e~' + k~_p e~ + M~ T(r_i) M~^-1 F_c

Signs as the code defines them: e = desired - measured (position; rotation vector of
R_des R^T), e' = twist_des - twist (world-frame angular velocity), F_c the contact wrench ON
the object at its centre of mass, world frame (force [N], moment [N m]). A body that follows
its impedance has r = 0; the figure of merit per axis is RMS(r) / RMS(k_p e) over a window
of steady contact (issue 26 item 7 asks for at most 10 %).

The end-effector's contact term is the one MIC's Eq. 15b commands: the object's compliant
response M~^-1 F_c carried to the grasp point by rigid-body kinematics, T(r) = [[1, -[r]x],
[0, 1]] with r_i = R r_i,body from the centre of mass to grasp i (R the measured object
rotation the controller used). In rotation it is the contact moment at the centre of mass
itself; in the paper's 1-DOF case, F_c (Eq. 14 verbatim). M~, k~_d, k~_p are the end-effector
gains (``controller.ee_gains``, by default the object's).

What is read, and from where:
- /mic/state: e (``object_position_error``, ``object_orientation_error``), e'
  (``object_twist_error``), the measured object rotation (``object_pose``), the estimate
  F_c_hat (``contact_wrench_estimated``), each end-effector's e~ (``ee_position_error[*]``,
  ``ee_orientation_error[*]``) and the arm names. /mic/state does not carry e~': it is
  differentiated from e~.
- /sim/contact_wrench: the ground-truth F_c (same point and frame as F_c_hat), matched to
  /mic/state by stamp (the tick answering the sensor sample of that instant).
- the recording's metadata ``mic_scenario_controller``: the controller's effective scenario
  (gains, grasp points), unless a scenario is passed in.

``contact="true"`` (default) puts the ground truth in F_c (the impedance against the contact
the body really meets), ``contact="estimated"`` the controller's F_c_hat (the impedance the law
imposed, Eq. 17 with F̂_c). Derivatives come from a Savitzky-Golay filter
(``scipy.signal.savgol_filter``: a local least-squares polynomial of order ``polyorder`` over
``window_s`` seconds, differentiated analytically): e'' from the recorded e' (object), e~' and
e~'' from e~ (end-effectors). Steady contact: a window given by the caller, by default the last
30 % of the run (as the suite's contact-force peak-to-peak), reported with the fraction of its
samples in contact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from mic_controller import topics
from mic_controller.analysis import metrics as m
from mic_controller.analysis.mcap_reader import McapRun
from mic_controller.core.spatial import rotation_from_quaternion
from mic_controller.scenario import Scenario, parse_scenario, read_yaml
from mic_controller.wire.cdr import CdrDecoder

FloatArray = NDArray[np.float64]
Contact = Literal["true", "estimated"]

AXES = ("x", "y", "z", "rx", "ry", "rz")
OBJECT = "object"
DEFAULT_WINDOW_S = 0.051  # Savitzky-Golay window [s]: 51 samples at 1 kHz
DEFAULT_POLYORDER = 3
_STAMP = ["header.stamp.sec", "header.stamp.nanosec"]
_XYZ = ("x", "y", "z")


def _vec_fields(prefix: str) -> list[str]:
    return [f"{prefix}.{a}" for a in _XYZ]


def _vec(tab: dict[str, NDArray[Any]], prefix: str) -> FloatArray:
    """(n, 3) from the x, y, z columns under ``prefix``; (n, k, 3) for a ``[*]`` prefix."""
    return np.stack([np.asarray(tab[f"{prefix}.{a}"], dtype=np.float64) for a in _XYZ], axis=-1)


# --- the arithmetic ----------------------------------------------------------------------
def savgol_samples(window_s: float, dt: float, polyorder: int) -> int:
    """The filter window in samples: ``window_s`` [s] at ``dt`` [s], made odd, at least
    polyorder + 2."""
    return max(round(window_s / dt) | 1, (polyorder + 2) | 1)


def savgol_derivative(
    x: FloatArray, dt: float, deriv: int, window_s: float, polyorder: int
) -> FloatArray:
    """d^deriv x / dt^deriv along axis 0 of ``x`` sampled every ``dt`` [s]: the Savitzky-Golay
    filter of order ``polyorder`` over ``window_s`` [s] (an odd number of samples, at least
    polyorder + 2), the polynomial's own derivative near the ends (mode ``interp``)."""
    n = savgol_samples(window_s, dt, polyorder)
    if len(x) < n:
        raise ValueError(f"{len(x)} samples: fewer than the {n} of one filter window")
    return np.asarray(
        savgol_filter(x, n, polyorder, deriv=deriv, delta=dt, axis=0, mode="interp"),
        dtype=np.float64,
    )


def transport_twist(twist: FloatArray, r: FloatArray) -> FloatArray:
    """T(r) twist = (v - r x w, w) row by row: twists (k, 6) at the centre of mass, at points r
    (k, 3) (the kinematics of :func:`mic_controller.core.laws._transport_twist`)."""
    return np.concatenate([twist[:, :3] - np.cross(r, twist[:, 3:]), twist[:, 3:]], axis=1)


def grasp_contact_term(m_des: FloatArray, wrench: FloatArray, r: FloatArray) -> FloatArray:
    """M T(r) M^-1 F_c (k, 6): the contact term of an end-effector's impedance (Eq. 15b), for
    contact wrenches (k, 6) at the centre of mass and grasp points r (k, 3) from it."""
    compliance = np.asarray(np.linalg.solve(m_des, wrench.T).T, dtype=np.float64)
    return np.asarray(transport_twist(compliance, r) @ m_des.T, dtype=np.float64)


def impedance_residual(
    m_des: FloatArray,
    k_d: FloatArray,
    k_p: FloatArray,
    e: FloatArray,
    e_rate: FloatArray,
    e_accel: FloatArray,
    contact: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """(M e'' + k_d e' + k_p e + F_c, k_p e), each (k, 6), for 6x6 gains and (k, 6) series."""
    kp_e = e @ k_p.T
    residual = e_accel @ m_des.T + e_rate @ k_d.T + kp_e + contact
    return np.asarray(residual, dtype=np.float64), np.asarray(kp_e, dtype=np.float64)


# --- the result --------------------------------------------------------------------------
@dataclass(frozen=True)
class AxisResidual:
    """One body's fit to its impedance on one axis, over the window: RMS of the residual
    and of k_p e [N or N m], and of the contact term it balances."""

    body: str  # "object" or an arm's name
    axis: str  # one of AXES
    rms_residual: float
    rms_kp_e: float
    rms_contact: float

    @property
    def ratio(self) -> float:
        """RMS(residual) / RMS(k_p e) (inf when k_p e is 0 and the residual is not)."""
        if self.rms_kp_e > 0.0:
            return self.rms_residual / self.rms_kp_e
        return 0.0 if self.rms_residual == 0.0 else math.inf


@dataclass(frozen=True)
class ResidualTable:
    """The residual of every body on every axis over ``window`` [s]; ``samples`` ticks in it,
    ``contact_fraction`` of them in contact (|F_c| > 0, ground truth); ``contact`` the source of
    F_c; ``derivative`` how e'' (and e~') were obtained."""

    rows: list[AxisResidual]
    window: tuple[float, float]
    samples: int
    contact_fraction: float
    contact: Contact
    derivative: str

    def row(self, body: str, axis: str) -> AxisResidual:
        for r in self.rows:
            if r.body == body and r.axis == axis:
                return r
        raise KeyError(f"no row for {body} {axis}")

    @property
    def bodies(self) -> list[str]:
        return list(dict.fromkeys(r.body for r in self.rows))

    def failing(self, limit: float = 0.10, axes: Sequence[str] = AXES) -> list[AxisResidual]:
        """The rows on ``axes`` whose ratio exceeds ``limit`` (or is not a number)."""
        return [r for r in self.rows if r.axis in axes and not r.ratio <= limit]

    def markdown(self) -> str:
        """The table in Markdown, one row per body and axis, with its provenance above."""
        source = (
            "ground truth /sim/contact_wrench"
            if self.contact == "true"
            else "estimate F_c_hat on /mic/state"
        )
        lines = [
            f"window {self.window[0]:.3f}-{self.window[1]:.3f} s, {self.samples} ticks, "
            f"{100.0 * self.contact_fraction:.1f} % in contact; F_c: {source}; {self.derivative}",
            "",
            "| body | axis | RMS residual | RMS k_p e | RMS contact term | ratio |",
            "|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            unit = "N" if r.axis in AXES[:3] else "N m"
            lines.append(
                f"| {r.body} | {r.axis} | {r.rms_residual:.4g} {unit} | {r.rms_kp_e:.4g} {unit} "
                f"| {r.rms_contact:.4g} {unit} | {100.0 * r.ratio:.2f} % |"
            )
        return "\n".join(lines)


# --- reading a run -----------------------------------------------------------------------
@dataclass
class ImpedanceSeries:
    """What the residuals need of one run, per /mic/state tick (k ticks, n arms): time [s],
    object error e and its rate e' (k, 6), measured object rotation (k, 3, 3), estimated and
    true contact wrench (k, 6; the true one NaN where /sim/contact_wrench has no sample of that
    stamp), end-effector errors e~ (k, n, 6), arm names, and the controller's scenario (None
    when the recording does not carry it)."""

    t: FloatArray
    object_error: FloatArray
    object_error_rate: FloatArray
    object_rotation: FloatArray
    contact_estimated: FloatArray
    contact_true: FloatArray
    ee_error: FloatArray
    arm_names: list[str]
    scenario: Scenario | None


def _stamp_ns(tab: dict[str, NDArray[Any]]) -> NDArray[np.int64]:
    sec = np.asarray(tab["header.stamp.sec"], dtype=np.int64)
    return sec * 1_000_000_000 + np.asarray(tab["header.stamp.nanosec"], dtype=np.int64)


_STATE_FIELDS = [
    *_STAMP,
    *_vec_fields("object_position_error"),
    *_vec_fields("object_orientation_error"),
    *_vec_fields("object_twist_error.linear"),
    *_vec_fields("object_twist_error.angular"),
    *[f"object_pose.orientation.{a}" for a in ("x", "y", "z", "w")],
    *_vec_fields("contact_wrench_estimated.force"),
    *_vec_fields("contact_wrench_estimated.torque"),
    *_vec_fields("ee_position_error[*]"),
    *_vec_fields("ee_orientation_error[*]"),
]
_CONTACT_FIELDS = [*_STAMP, *_vec_fields("wrench.force"), *_vec_fields("wrench.torque")]


def read_impedance_series(path: str | Path) -> ImpedanceSeries:
    """The series of one MCAP run (raises McapError when it cannot be read, ValueError when it
    has no /mic/state)."""
    wanted = {topics.MIC_STATE: _STATE_FIELDS, topics.CONTACT_WRENCH: _CONTACT_FIELDS}
    parts: dict[str, list[dict[str, NDArray[Any]]]] = {k: [] for k in wanted}
    arm_names: list[str] = []
    decoders: dict[int, CdrDecoder] = {}
    with McapRun(path) as run:
        for batch in run.batches():
            for cid, cb in batch.items():
                fields = wanted.get(cb.channel.topic)
                schema = run.schemas.get(cb.channel.schema_id)
                if fields is None or schema is None:
                    continue
                decoder = decoders.get(cid)
                if decoder is None:
                    decoder = CdrDecoder(schema.name, schema.data.decode(errors="replace"))
                    decoders[cid] = decoder
                if cb.channel.topic == topics.MIC_STATE and not arm_names:
                    arm_names = [str(a) for a in decoder.decode(cb.data[0])["arm_names"]]
                parts[cb.channel.topic].append(decoder.table(cb.data, fields))
        controller_view = run.metadata.get("mic_scenario_controller", {})
    if not parts[topics.MIC_STATE]:
        raise ValueError(f"{path}: no {topics.MIC_STATE} messages")
    state = {f: np.concatenate([p[f] for p in parts[topics.MIC_STATE]]) for f in _STATE_FIELDS}
    stamp = _stamp_ns(state)
    quat = np.stack([state[f"object_pose.orientation.{a}"] for a in ("x", "y", "z", "w")], axis=1)
    contact_true = np.full((len(stamp), 6), np.nan)
    if parts[topics.CONTACT_WRENCH]:
        tab = {
            f: np.concatenate([p[f] for p in parts[topics.CONTACT_WRENCH]]) for f in _CONTACT_FIELDS
        }
        wrench = np.concatenate([_vec(tab, "wrench.force"), _vec(tab, "wrench.torque")], axis=1)
        i_state, i_contact = m.match_stamps(_stamp_ns(tab), stamp)
        contact_true[i_state] = wrench[i_contact]
    scenario = None
    if "yaml" in controller_view:
        source = Path(controller_view.get("file") or "recorded.controller.yaml")
        scenario = parse_scenario(read_yaml(controller_view["yaml"]), source)
    ee = np.concatenate(
        [_vec(state, "ee_position_error[*]"), _vec(state, "ee_orientation_error[*]")], axis=2
    )
    return ImpedanceSeries(
        t=np.asarray((stamp - (stamp[0] if stamp[0] > 1e15 else 0)) * 1e-9, dtype=np.float64),
        object_error=np.concatenate(
            [_vec(state, "object_position_error"), _vec(state, "object_orientation_error")],
            axis=1,
        ),
        object_error_rate=np.concatenate(
            [_vec(state, "object_twist_error.linear"), _vec(state, "object_twist_error.angular")],
            axis=1,
        ),
        object_rotation=np.array([rotation_from_quaternion(q) for q in quat]),
        contact_estimated=np.concatenate(
            [
                _vec(state, "contact_wrench_estimated.force"),
                _vec(state, "contact_wrench_estimated.torque"),
            ],
            axis=1,
        ),
        contact_true=contact_true,
        ee_error=ee,
        arm_names=arm_names or [f"arm {k}" for k in range(ee.shape[1])],
        scenario=scenario,
    )


# --- the table ---------------------------------------------------------------------------
def _uniform(series: ImpedanceSeries) -> tuple[ImpedanceSeries, float]:
    """The series on a uniform time grid (the median period; linear interpolation where ticks
    are missing or repeated: Savitzky-Golay assumes uniform samples) and that period [s]."""
    t = series.t
    dt = m.sample_period(t)
    if not dt > 0.0:
        raise ValueError("fewer than two /mic/state ticks")
    steps = np.diff(t)
    if np.all(np.abs(steps - dt) <= 1e-3 * dt):
        return series, dt
    keep = np.concatenate(([True], steps > 0.0))
    t_kept = t[keep]
    grid = t_kept[0] + dt * np.arange(math.floor((t_kept[-1] - t_kept[0]) / dt + 1e-6) + 1)

    def resample(x: FloatArray) -> FloatArray:
        flat = x[keep].reshape(len(t_kept), -1)
        cols = [np.interp(grid, t_kept, flat[:, j]) for j in range(flat.shape[1])]
        return np.stack(cols, axis=1).reshape((len(grid), *x.shape[1:]))

    rotation = resample(series.object_rotation)
    u, _, vt = np.linalg.svd(rotation)  # back onto SO(3)
    return (
        ImpedanceSeries(
            grid,
            resample(series.object_error),
            resample(series.object_error_rate),
            u @ vt,
            resample(series.contact_estimated),
            resample(series.contact_true),
            resample(series.ee_error),
            series.arm_names,
            series.scenario,
        ),
        dt,
    )


def _rows(
    body: str, residual: FloatArray, kp_e: FloatArray, contact: FloatArray
) -> list[AxisResidual]:
    return [
        AxisResidual(body, axis, m.rms(residual[:, j]), m.rms(kp_e[:, j]), m.rms(contact[:, j]))
        for j, axis in enumerate(AXES)
    ]


def impedance_residuals(
    run: str | Path | ImpedanceSeries,
    window: tuple[float, float] | None = None,
    contact: Contact = "true",
    scenario: Scenario | None = None,
    window_s: float = DEFAULT_WINDOW_S,
    polyorder: int = DEFAULT_POLYORDER,
) -> ResidualTable:
    """The residual table of a run (an MCAP file or its series) over ``window`` [s] (None: the
    last 30 % of the run): the object and every end-effector, per axis.

    Gains and grasp points come from ``scenario``, else from the controller view the
    recording carries (mic_node parameters that override the file's gains are not in it: pass
    the scenario they make). Raises ValueError when neither is there, when the window holds no
    tick, or with ``contact="true"`` when the window has ticks without a ground-truth sample.
    """
    series = run if isinstance(run, ImpedanceSeries) else read_impedance_series(run)
    scenario = scenario or series.scenario
    if scenario is None:
        raise ValueError("no scenario: the recording carries no controller view; pass one")
    series, dt = _uniform(series)
    t = series.t
    if window is None:
        window = m.default_window(float(t[-1]))
    mask = m.window_mask(t, window)
    if not mask.any():
        raise ValueError(f"no /mic/state tick in the window {window[0]}-{window[1]} s")
    true_in_window = series.contact_true[mask]
    if contact == "true" and not np.isfinite(true_in_window).all():
        raise ValueError(f"ticks without {topics.CONTACT_WRENCH} in the window: use 'estimated'")
    wrench = series.contact_true if contact == "true" else series.contact_estimated
    touching = np.linalg.norm(np.nan_to_num(true_in_window[:, :3]), axis=1) > 0.0
    derivative = (
        f"e'' = d/dt of the recorded e' (object), e~' and e~'' of e~ (end-effectors): "
        f"scipy.signal.savgol_filter, order {polyorder}, "
        f"{savgol_samples(window_s, dt, polyorder)} samples ({window_s * 1e3:g} ms)"
    )

    def diag(v: NDArray[Any]) -> FloatArray:
        return np.diag(np.asarray(v, dtype=np.float64))

    ctrl = scenario.controller
    gains = ctrl.object_gains
    e_accel = savgol_derivative(series.object_error_rate, dt, 1, window_s, polyorder)
    res, kp_e = impedance_residual(
        diag(gains.m_des),
        diag(gains.k_d),
        diag(gains.k_p),
        series.object_error,
        series.object_error_rate,
        e_accel,
        wrench,
    )
    rows = _rows(OBJECT, res[mask], kp_e[mask], wrench[mask])

    ee = ctrl.ee_gains
    m_ee, kd_ee, kp_ee = diag(ee.m_des), diag(ee.k_d), diag(ee.k_p)
    grasp_of = {g.arm: g for g in scenario.grasps}
    for i, arm in enumerate(series.arm_names):
        grasp = grasp_of.get(arm, scenario.grasps[i] if i < len(scenario.grasps) else None)
        if grasp is None:
            raise ValueError(f"no grasp for arm {arm} in the scenario")
        r = series.object_rotation @ np.asarray(grasp.position, dtype=np.float64)
        e_i = series.ee_error[:, i]
        term = grasp_contact_term(m_ee, wrench, r)
        res_i, kp_e_i = impedance_residual(
            m_ee,
            kd_ee,
            kp_ee,
            e_i,
            savgol_derivative(e_i, dt, 1, window_s, polyorder),
            savgol_derivative(e_i, dt, 2, window_s, polyorder),
            term,
        )
        rows += _rows(arm, res_i[mask], kp_e_i[mask], term[mask])
    return ResidualTable(
        rows=rows,
        window=(float(window[0]), float(window[1])),
        samples=int(mask.sum()),
        contact_fraction=float(np.mean(touching)),
        contact=contact,
        derivative=derivative,
    )
