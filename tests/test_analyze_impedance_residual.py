"""The impedance residual (analysis.impedance_residual) on series with known answers: bodies
that follow their impedance exactly, one that misses it by a known amount, and a recording."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

from mic_controller.analysis.impedance_residual import (
    AXES,
    OBJECT,
    ImpedanceSeries,
    grasp_contact_term,
    impedance_residuals,
    read_impedance_series,
    savgol_derivative,
    transport_twist,
)
from mic_controller.core.spatial import quaternion_from_rotation, rotation_from_vector
from mic_controller.scenario import Scenario, load_scenario
from mic_controller.wire.msgdef import message_definition

DT = 1e-3
YAW = 0.6  # [rad] the object's (constant) rotation about z
F_C = np.array([6.0, -30.0, 7.0, -2.0, -1.5, -3.0])  # contact wrench at the centre of mass


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("dual_arm_box_turn")


def _diag(v: np.ndarray | list[float]) -> np.ndarray:
    return np.diag(np.asarray(v, dtype=np.float64))


def _response(
    m: np.ndarray, k_d: np.ndarray, k_p: np.ndarray, load: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """e and e' (k, 6) of M e'' + k_d e' + k_p e = -load per axis (diagonal gains), from a
    transient of 1 cm / 0.1 rad on the static deflection -load / k_p."""
    e = np.empty((len(t), 6))
    rate = np.empty((len(t), 6))
    for j in range(6):
        s = np.roots([m[j, j], k_d[j, j], k_p[j, j]])[0]
        c = (0.01 if j < 3 else 0.1) * (1.0 + 1.0j)
        e[:, j] = -load[j] / k_p[j, j] + np.real(c * np.exp(s * t))
        rate[:, j] = np.real(c * s * np.exp(s * t))
    return e, rate


def exact_series(scenario: Scenario, duration_s: float = 2.0) -> ImpedanceSeries:
    """The object and both end-effectors obeying their impedance exactly against F_C."""
    t = np.arange(0.0, duration_s, DT)
    R = rotation_from_vector(np.array([0.0, 0.0, YAW]))
    g = scenario.controller.object_gains
    e, rate = _response(_diag(g.m_des), _diag(g.k_d), _diag(g.k_p), F_C, t)
    ee = scenario.controller.ee_gains
    m_ee, kd_ee, kp_ee = _diag(ee.m_des), _diag(ee.k_d), _diag(ee.k_p)
    ee_error = np.empty((len(t), 2, 6))
    for i, grasp in enumerate(scenario.grasps):
        load = grasp_contact_term(m_ee, F_C[None, :], (R @ grasp.position)[None, :])[0]
        ee_error[:, i], _ = _response(m_ee, kd_ee, kp_ee, load, t)
    return ImpedanceSeries(
        t=t,
        object_error=e,
        object_error_rate=rate,
        object_rotation=np.repeat(R[None], len(t), axis=0),
        contact_estimated=np.tile(F_C, (len(t), 1)),
        contact_true=np.tile(F_C, (len(t), 1)),
        ee_error=ee_error,
        arm_names=[g.arm for g in scenario.grasps],
        scenario=scenario,
    )


def test_savitzky_golay_differentiates_a_cubic_exactly() -> None:
    t = np.arange(0.0, 1.0, DT)
    x = (2.0 - 3.0 * t + 0.5 * t**2 + 4.0 * t**3)[:, None]
    np.testing.assert_allclose(
        savgol_derivative(x, DT, 1, 0.051, 3)[:, 0], -3.0 + t + 12.0 * t**2, atol=1e-9
    )
    np.testing.assert_allclose(
        savgol_derivative(x, DT, 2, 0.051, 3)[:, 0], 1.0 + 24.0 * t, atol=1e-6
    )
    with pytest.raises(ValueError, match="fewer than"):
        savgol_derivative(x[:10], DT, 1, 0.051, 3)


def test_the_grasp_contact_term_is_f_c_carried_by_rigid_body_kinematics() -> None:
    m = _diag([4.0, 4.0, 4.0, 0.5, 0.5, 0.5])
    wrench = F_C[None, :]
    np.testing.assert_allclose(grasp_contact_term(m, wrench, np.zeros((1, 3))), wrench)
    r = np.array([[0.1, -0.2, 0.05]])
    term = grasp_contact_term(m, wrench, r)[0]
    np.testing.assert_allclose(term[3:], F_C[3:])  # the moment at the centre of mass
    np.testing.assert_allclose(term[:3], F_C[:3] - 4.0 * np.cross(r[0], F_C[3:] / 0.5))
    twist = np.array([[1.0, 2.0, 3.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(
        transport_twist(twist, np.array([[1.0, 0.0, 0.0]])), [[1.0, 3.0, 3.0, 0.0, 0.0, 1.0]]
    )


def test_bodies_that_follow_their_impedance_leave_no_residual(scenario: Scenario) -> None:
    """A transient (the e'' and e' terms matter) on the static deflection, every axis. What
    is left is the filter's error on the transient: 0.35 % at most with the 51 ms window."""
    table = impedance_residuals(exact_series(scenario), window=(0.1, 1.0))
    assert table.bodies == [OBJECT, "left", "right"]
    assert table.samples == 901 and table.contact_fraction == 1.0
    assert len(table.rows) == 3 * len(AXES)
    for row in table.rows:
        assert row.rms_kp_e > 0.0
        assert row.ratio < 0.01, (row.body, row.axis, row.ratio)
    assert table.failing(0.01) == []
    assert "savgol_filter" in table.derivative and "| object | rz |" in table.markdown()


def test_a_contact_20_percent_stronger_than_the_impedance_balances_reads_20_percent(
    scenario: Scenario,
) -> None:
    series = exact_series(scenario, duration_s=4.0)
    series.contact_true = 1.2 * series.contact_true
    steady = impedance_residuals(series, window=(3.0, 4.0))  # the transient has died out
    for axis in AXES:
        assert steady.row(OBJECT, axis).ratio == pytest.approx(0.2, rel=1e-3)
    assert {(r.body, r.axis) for r in steady.failing(0.10)} >= {(OBJECT, a) for a in AXES}
    # The controller's estimate is still the contact the bodies balance.
    estimated = impedance_residuals(series, window=(3.0, 4.0), contact="estimated")
    assert estimated.failing(1e-3) == []


def test_the_window_and_the_inputs_are_checked(scenario: Scenario) -> None:
    series = exact_series(scenario)
    with pytest.raises(ValueError, match="no /mic/state tick"):
        impedance_residuals(series, window=(5.0, 6.0))
    series.contact_true[1500] = np.nan
    with pytest.raises(ValueError, match="/sim/contact_wrench"):
        impedance_residuals(series, window=(1.0, 2.0))
    impedance_residuals(series, window=(1.0, 2.0), contact="estimated")
    series.scenario = None
    with pytest.raises(ValueError, match="no scenario"):
        impedance_residuals(series)
    assert impedance_residuals(series, window=(1.0, 2.0), scenario=scenario, contact="estimated")


def _vec(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def test_a_recording_reads_back_to_the_series_and_a_missing_tick_is_bridged(
    scenario: Scenario, tmp_path: Path
) -> None:
    series = exact_series(scenario)
    path = tmp_path / "turn.mcap"
    file = path.open("wb")
    writer = Writer(file, compression=CompressionType.NONE)
    schemas = {
        topic: writer.register_msgdef(name, message_definition(name)[1])
        for topic, name in (
            ("/sim/contact_wrench", "geometry_msgs/msg/WrenchStamped"),
            ("/mic/state", "mic_msgs/msg/MicState"),
        )
    }
    dropped = {700}
    q = quaternion_from_rotation(series.object_rotation[0])
    for k, t in enumerate(series.t):
        if k in dropped:
            continue
        ns = round(t * 1e9)
        header = {
            "stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000},
            "frame_id": "world",
        }
        f = series.contact_true[k]
        writer.write_message(
            "/sim/contact_wrench",
            schemas["/sim/contact_wrench"],
            {"header": header, "wrench": {"force": _vec(f[:3]), "torque": _vec(f[3:])}},
            log_time=ns,
        )
        e, rate = series.object_error[k], series.object_error_rate[k]
        writer.write_message(
            "/mic/state",
            schemas["/mic/state"],
            {
                "header": header,
                "object_pose": {
                    "position": _vec(np.zeros(3)),
                    "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
                },
                "object_position_error": _vec(e[:3]),
                "object_orientation_error": _vec(e[3:]),
                "object_twist_error": {"linear": _vec(rate[:3]), "angular": _vec(rate[3:])},
                "contact_wrench_estimated": {"force": _vec(f[:3]), "torque": _vec(f[3:])},
                "arm_names": series.arm_names,
                "ee_position_error": [_vec(series.ee_error[k, i, :3]) for i in range(2)],
                "ee_orientation_error": [_vec(series.ee_error[k, i, 3:]) for i in range(2)],
            },
            log_time=ns + 1000,
        )
    writer.finish()
    file.close()
    read = read_impedance_series(path)
    keep = np.array([k not in dropped for k in range(len(series.t))])
    np.testing.assert_allclose(read.t, series.t[keep], atol=1e-12)
    np.testing.assert_allclose(read.object_error, series.object_error[keep])
    np.testing.assert_allclose(read.ee_error, series.ee_error[keep])
    np.testing.assert_allclose(read.contact_true, series.contact_true[keep])
    np.testing.assert_allclose(read.object_rotation, series.object_rotation[keep], atol=1e-12)
    assert read.arm_names == ["left", "right"] and read.scenario is None  # no controller view
    table = impedance_residuals(path, window=(0.1, 1.0), scenario=scenario)
    for row in table.rows:
        assert row.ratio < 0.01, (row.body, row.axis, row.ratio)
    assert not math.isnan(table.row("right", "ry").rms_residual)
