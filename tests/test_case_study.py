"""The paper's Sec. IV case study, reproduced with the core's laws: one test per claim.

A claim that does not hold in our reproduction is an ``xfail(strict=True)`` whose reason says
what we find instead; docs/case_study.md has the numbers. Simulations are cached per
study, so the claims that share a run pay for it once.
"""

from __future__ import annotations

import functools
import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import linalg

from mic_controller import case_study as cs
from mic_controller.case_study import CaseStudy, Gains, Plant
from mic_controller.core.estimator import EstimatorMode
from mic_controller.core.laws import Law

NOMINAL_MIC = CaseStudy(law=Law.MIC)
NOMINAL_OIC = CaseStudy(law=Law.OIC)
UNDAMPED = Plant(b2=0.0)


@functools.cache
def run(study: CaseStudy) -> cs.Run:
    return cs.simulate(study)


@functools.cache
def metrics(study: CaseStudy) -> cs.Metrics:
    return cs.metrics(run(study))


@functools.cache
def linear(study: CaseStudy, in_contact: bool, filtered: bool) -> cs.LinearModel:
    return cs.linearize(study, in_contact, filtered)


def peak_to_peak(r: cs.Run, a: float, b: float) -> float:
    inside = (r.t >= a) & (r.t <= b)
    return float(np.ptp(r.contact_force[inside]))


# --------------------------------------------------------------------------------------
# The set-up: what the controller sees, the filter, the integration
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("law", [Law.MIC, Law.OIC])
@pytest.mark.parametrize("in_contact", [False, True])
def test_the_controller_never_sees_the_end_effector_position_x2(law: Law, in_contact: bool) -> None:
    gain = cs.controller_gain(CaseStudy(law=law), in_contact)
    assert gain[[cs.X2, cs.V2, cs.F, cs.FDOT]] == pytest.approx(0.0, abs=1e-6)
    # MIC feeds back the encoder (x1, x1'); OIC only the object (x3, x3').
    if law is Law.MIC:
        assert abs(gain[cs.X1]) > 1.0 and abs(gain[cs.V1]) > 1.0
    else:
        assert gain[[cs.X1, cs.V1]] == pytest.approx(0.0, abs=1e-6)


def test_the_actuator_filter_is_the_second_order_butterworth_at_30_rad_s() -> None:
    # Eq. 22 with the Butterworth's sqrt(2) w0 s: poles at w0 exp(+-j 3 pi / 4), -3 dB at w0.
    A = cs.extended_matrix(Plant(), in_contact=False)
    poles = np.linalg.eigvals(A[np.ix_([cs.F, cs.FDOT], [cs.F, cs.FDOT])])
    expected = 30.0 * np.exp(1j * np.array([3.0, -3.0]) * np.pi / 4.0)
    assert sorted(poles, key=lambda p: p.imag) == pytest.approx(
        sorted(expected, key=lambda p: p.imag)
    )
    gain_at_w0 = 30.0**2 / abs((30.0j) ** 2 + math.sqrt(2.0) * 30.0 * 30.0j + 30.0**2)
    assert gain_at_w0 == pytest.approx(1.0 / math.sqrt(2.0))


def test_the_springs_are_free_and_the_plant_at_rest_at_the_initial_condition() -> None:
    plant = Plant()
    z = plant.initial_state()
    assert z[cs.X2] - z[cs.X1] == pytest.approx(plant.l1)
    assert z[cs.X3] - z[cs.X2] == pytest.approx(plant.l2)
    assert cs.plant_derivative(z, 0.0, plant, in_contact=False) == pytest.approx(0.0)


@pytest.mark.parametrize("in_contact", [False, True])
@pytest.mark.parametrize("h", [1e-3, 4e-4, 3.3e-4, 1e-6, 0.0])
def test_the_sub_step_matrix_exponential_is_scipys(in_contact: bool, h: float) -> None:
    M = cs.extended_matrix(Plant(), in_contact) * h
    assert cs.expm_taylor(M) == pytest.approx(linalg.expm(M), rel=1e-12, abs=1e-13)


def test_halving_the_exact_step_changes_nothing() -> None:
    plant, dt = Plant(), 1e-3
    z = plant.initial_state()
    z[:3] += plant.x_w - 1e-4 - z[cs.X3]  # 0.1 mm from the wall at 0.3 m/s: hits it at 0.33 ms
    z[cs.V3] = z[cs.V2] = z[cs.V1] = 0.3
    one, mode_one, switches = cs.ExactPropagator(plant, dt).step(z, 200.0, False)
    half = cs.ExactPropagator(plant, dt / 2.0)
    mid, mode_mid, _ = half.step(z, 200.0, False)
    two, mode_two, _ = half.step(mid, 200.0, mode_mid)
    assert switches and mode_one and mode_two
    assert one == pytest.approx(two, rel=1e-10, abs=1e-12)


def test_the_exact_integrator_agrees_with_scipy_radau_through_impacts() -> None:
    # OIC to 2.0 s: the first impact, and the object leaving the wall again.
    study = replace(NOMINAL_OIC, duration=2.0)
    exact, radau = cs.simulate(study), cs.simulate(study, integrator="radau")
    assert len(exact.contact_changes) >= 2
    assert [s for s, _ in exact.contact_changes] == pytest.approx(
        [s for s, _ in radau.contact_changes], abs=1e-6
    )
    assert np.max(np.abs(exact.state[:, :3] - radau.state[:, :3])) < 1e-6  # [m], << 1 mm
    assert np.max(np.abs(exact.contact_force - radau.contact_force)) < 1e-3  # [N], << 1 N
    assert np.max(np.abs(exact.applied - radau.applied)) < 1e-3


# --------------------------------------------------------------------------------------
# Claim: MIC smooth, the object stops at the obstacle; OIC in a limit cycle with impacts
# --------------------------------------------------------------------------------------
def test_mic_gives_a_smooth_response_and_the_object_stops_at_the_obstacle() -> None:
    m = metrics(NOMINAL_MIC)
    assert not m.diverged
    assert m.t_contact_last_s is not None and m.t_contact_last_s < 2.5  # in contact for good
    assert m.contacts_in_window == 0
    assert m.fc_pp_n < cs.OSCILLATION_THRESHOLD_N and m.osc_freq_hz is None
    # The impedance holds the object at the wall: f_c = -k_p e (Eq. 5 at rest), e ~ 0.3 m.
    assert m.e_final_m == pytest.approx(0.3, abs=2e-3)
    assert m.fc_final_n == pytest.approx(-NOMINAL_MIC.gains.k_p * m.e_final_m, abs=0.5)


def test_oic_keeps_a_limit_cycle_with_persistent_impact_force() -> None:
    r, m = run(NOMINAL_OIC), metrics(NOMINAL_OIC)
    assert not m.diverged
    assert m.contacts_in_window >= 5  # it leaves the wall and hits it again, every cycle
    assert m.fc_pp_n > 50.0
    assert m.osc_freq_hz == pytest.approx(2.1, abs=0.2)
    # A cycle, not a decaying transient: the amplitude of 7-10 s matches that of 5.5-7 s.
    assert m.fc_pp_n == pytest.approx(peak_to_peak(r, 5.5, 7.0), rel=0.1)


def test_the_oic_limit_cycle_comes_from_the_filtered_loop_being_unstable_in_contact() -> None:
    # Our finding, not the paper's: with the Eq. 22 filter, OIC's in-contact loop has a pair
    # of roots just right of the axis, at the limit cycle's frequency; contact loss bounds it.
    lin = linear(NOMINAL_OIC, True, True)
    assert 0.0 < lin.max_real_part < 0.5
    leading = lin.eigenvalues[0]
    assert abs(leading.imag) / (2.0 * math.pi) == pytest.approx(
        metrics(NOMINAL_OIC).osc_freq_hz, rel=0.1
    )
    assert linear(NOMINAL_OIC, True, False).stable  # without the filter it settles


@pytest.mark.parametrize("law", [Law.MIC, Law.OIC])
@pytest.mark.parametrize("in_contact", [False, True])
def test_both_laws_are_stable_in_both_phases_without_the_filter(law: Law, in_contact: bool) -> None:
    # "Root locus analysis shows that both OIC and MIC are stable in both ... phases."
    assert linear(CaseStudy(law=law), in_contact, False).stable


def test_the_object_first_touches_the_wall_at_1_65_s_and_mic_holds_it_from_2_0_s() -> None:
    mic, oic = metrics(NOMINAL_MIC), metrics(NOMINAL_OIC)
    assert mic.t_contact_s == pytest.approx(1.645, abs=0.01)
    assert oic.t_contact_s == pytest.approx(1.646, abs=0.01)
    # MIC bounces twice in the first 0.35 s of the impact, then stays at the wall.
    assert mic.contacts == 3
    assert mic.t_contact_last_s == pytest.approx(1.995, abs=0.01)


@pytest.mark.xfail(
    strict=True,
    reason="first contact is at 1.65 s for both laws (x3_des reaches 0.7 m at 1.20 s); only "
    "MIC's last, lasting contact begins at about 2.0 s, after two bounces",
)
def test_the_object_comes_into_contact_at_about_2_0_s() -> None:
    assert metrics(NOMINAL_MIC).t_contact_s == pytest.approx(2.0, abs=0.1)


# --------------------------------------------------------------------------------------
# Claim: the sums of the roots match the paper's formulas
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("in_contact", [False, True])
@pytest.mark.parametrize("gains", [Gains(), Gains(m_des=300.0, k_p=50.0, k_d=1400.0)])
def test_oic_sum_of_roots_matches_the_paper_formula(in_contact: bool, gains: Gains) -> None:
    lin = linear(CaseStudy(law=Law.OIC, gains=gains), in_contact, False)
    expected = cs.paper_sum_of_roots_oic(Plant())
    assert expected == pytest.approx(-34.5)
    assert lin.sum_of_roots == pytest.approx(expected, rel=1e-9)
    assert lin.eigenvalues.sum().real == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("in_contact", [False, True])
@pytest.mark.parametrize("gains", [Gains(), Gains(m_des=300.0, k_p=50.0, k_d=1400.0)])
def test_mic_sum_of_roots_matches_the_paper_formula_for_encoder_feedback_of_x1_weighted_by_m1(
    in_contact: bool, gains: Gains
) -> None:
    # The paper's -k_d/m_des term is MIC's end-effector damping acting on x1' (the encoder)
    # with the arm inertia H~ = m1: the same law with a 100 kg arm model gives it exactly.
    study = CaseStudy(law=Law.MIC, gains=gains, arm_mass=Plant().m1)
    lin = linear(study, in_contact, False)
    assert lin.sum_of_roots == pytest.approx(cs.paper_sum_of_roots_mic(Plant(), gains), rel=1e-9)


@pytest.mark.parametrize("in_contact", [False, True])
def test_mic_sum_of_roots_with_the_rigid_120_kg_arm_is_the_formula_with_h_equal_m1_plus_m2(
    in_contact: bool,
) -> None:
    p, g = Plant(), Gains()
    lin = linear(NOMINAL_MIC, in_contact, False)
    expected = cs.paper_sum_of_roots_oic(p) - (p.m1 + p.m2) * g.k_d / (g.m_des * p.m1)
    assert expected == pytest.approx(-42.9)
    assert lin.sum_of_roots == pytest.approx(expected, rel=1e-9)
    assert lin.sum_of_roots == pytest.approx(cs.derived_sum_of_roots(NOMINAL_MIC, False))
    assert lin.sum_of_roots != pytest.approx(cs.paper_sum_of_roots_mic(p, g), abs=0.5)


@pytest.mark.parametrize("k_d", [700.0, 2000.0])
def test_feeding_back_x2_instead_would_give_the_oic_sum_with_no_kd_in_it(k_d: float) -> None:
    # So the paper's MIC formula, which depends on k_d, needs the encoder coordinate x1.
    study = CaseStudy(law=Law.MIC, gains=Gains(k_d=k_d), encoder="m2")
    for in_contact in (False, True):
        lin = linear(study, in_contact, False)
        assert lin.sum_of_roots == pytest.approx(cs.paper_sum_of_roots_oic(Plant()), rel=1e-9)


@pytest.mark.parametrize("law", [Law.MIC, Law.OIC])
@pytest.mark.parametrize("in_contact", [False, True])
def test_the_filter_adds_its_own_roots_and_takes_kd_out_of_the_sum(
    law: Law, in_contact: bool
) -> None:
    p = Plant()
    lin = linear(CaseStudy(law=law), in_contact, True)
    expected = cs.paper_sum_of_roots_oic(p) - math.sqrt(2.0) * p.omega0
    assert lin.sum_of_roots == pytest.approx(expected, rel=1e-9)
    assert lin.sum_of_roots == pytest.approx(cs.derived_sum_of_roots(CaseStudy(law=law), True))


# --------------------------------------------------------------------------------------
# Claim: b2 = 0: MIC stable, OIC unstable, larger m_des or k_d do not save OIC
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("filtered", [False, True])
@pytest.mark.parametrize("in_contact", [False, True])
def test_undamped_object_mic_is_stable_in_free_space_and_in_contact(
    filtered: bool, in_contact: bool
) -> None:
    assert linear(CaseStudy(law=Law.MIC, plant=UNDAMPED), in_contact, filtered).stable


@pytest.mark.parametrize(
    ("in_contact", "filtered"),
    [
        (False, False),
        (True, False),
        (True, True),
        pytest.param(
            False,
            True,
            marks=pytest.mark.xfail(
                strict=True,
                reason="with the Eq. 22 filter the undamped OIC loop is stable in free space "
                "(max Re -0.146 1/s); it is unstable in contact and without the filter",
            ),
        ),
    ],
)
def test_undamped_object_oic_is_unstable(in_contact: bool, filtered: bool) -> None:
    assert not linear(CaseStudy(law=Law.OIC, plant=UNDAMPED), in_contact, filtered).stable


def test_undamped_object_oic_without_the_filter_diverges_in_simulation() -> None:
    plant = replace(UNDAMPED, filtered=False)
    oic = cs.metrics(cs.simulate(CaseStudy(law=Law.OIC, plant=plant, duration=4.0)))
    assert oic.diverged  # the k2 spring is stretched beyond 0.5 m at 1.75 s


def test_undamped_object_mic_settles_at_the_wall_in_simulation() -> None:
    r = run(CaseStudy(law=Law.MIC, plant=UNDAMPED))
    m = cs.metrics(r)
    assert not m.diverged and m.contacts_in_window == 0
    assert peak_to_peak(r, 9.0, 10.0) < 0.5 * peak_to_peak(r, 7.0, 8.0)  # decaying


def _still_unstable(gains: Gains, filtered: bool) -> bool:
    study = CaseStudy(law=Law.OIC, plant=UNDAMPED, gains=gains)
    return not all(linear(study, c, filtered).stable for c in (False, True))


FILTERED_MDES_XFAIL = pytest.mark.xfail(
    strict=True,
    reason="with the Eq. 22 filter m_des = 300 already makes the undamped OIC loop stable in "
    "both phases (max Re -0.15 1/s free, -0.63 in contact); the claim holds without the filter",
)


@pytest.mark.parametrize(
    ("m_des", "filtered"),
    [
        (300.0, False),
        (1000.0, False),
        pytest.param(300.0, True, marks=FILTERED_MDES_XFAIL),
        pytest.param(1000.0, True, marks=FILTERED_MDES_XFAIL),
    ],
)
def test_undamped_object_a_larger_desired_mass_does_not_stabilize_oic(
    m_des: float, filtered: bool
) -> None:
    assert _still_unstable(Gains(m_des=m_des), filtered)


@pytest.mark.xfail(
    strict=True,
    reason="without the filter, m_des above ~4750 (free space) and ~1900 (contact) does make "
    "the undamped OIC loop stable: the feedback fades and the roots approach the plant's",
)
def test_undamped_object_no_desired_mass_stabilizes_oic() -> None:
    assert _still_unstable(Gains(m_des=1.0e4), False)


@pytest.mark.parametrize(
    ("k_d", "filtered"),
    [
        (1400.0, False),
        (2800.0, False),
        (7000.0, False),
        pytest.param(
            1400.0,
            True,
            marks=pytest.mark.xfail(
                strict=True,
                reason="with the Eq. 22 filter k_d = 1400 makes the undamped OIC loop (barely) "
                "stable in both phases (max Re -0.072 1/s free, -0.023 in contact)",
            ),
        ),
        (2800.0, True),  # unstable again, in free space
    ],
)
def test_undamped_object_a_larger_damping_gain_does_not_stabilize_oic(
    k_d: float, filtered: bool
) -> None:
    assert _still_unstable(Gains(k_d=k_d), filtered)


# --------------------------------------------------------------------------------------
# Claim: the effect of m_des, k_p and k_d
# --------------------------------------------------------------------------------------
def test_a_larger_desired_mass_stabilizes_oic_but_makes_it_sluggish() -> None:
    heavy = CaseStudy(law=Law.OIC, gains=Gains(m_des=200.0))
    m, nominal = metrics(heavy), metrics(NOMINAL_OIC)
    assert linear(heavy, True, True).stable
    assert m.contacts_in_window == 0 and m.fc_pp_n < cs.OSCILLATION_THRESHOLD_N
    assert m.t_contact_s is not None and nominal.t_contact_s is not None
    assert m.t_contact_s > nominal.t_contact_s + 0.5  # reaches the wall 0.75 s later


def test_a_larger_kp_makes_the_oic_oscillation_worse_while_mic_stays_smooth() -> None:
    oic = metrics(CaseStudy(law=Law.OIC, gains=Gains(k_p=200.0)))
    mic = metrics(CaseStudy(law=Law.MIC, gains=Gains(k_p=200.0)))
    assert oic.fc_pp_n > 1.5 * metrics(NOMINAL_OIC).fc_pp_n
    assert oic.contacts_in_window >= 5
    assert mic.fc_pp_n < cs.OSCILLATION_THRESHOLD_N and mic.contacts_in_window == 0


@pytest.mark.parametrize(
    "k_d",
    [
        800.0,
        pytest.param(
            1400.0,
            marks=pytest.mark.xfail(
                strict=True,
                reason="above k_d ~ 843 the filtered in-contact OIC loop is stable: at "
                "k_d = 1400 the object no longer leaves the wall after 7 s and the "
                "oscillation (29 N peak-to-peak in 7-10 s) decays: the limit cycle is removed",
            ),
        ),
    ],
)
def test_a_larger_kd_lowers_the_oic_amplitude_without_removing_the_limit_cycle(
    k_d: float,
) -> None:
    study = CaseStudy(law=Law.OIC, gains=Gains(k_d=k_d))
    assert not linear(study, True, True).stable  # a limit cycle, not a decaying transient
    m = metrics(study)
    assert m.fc_pp_n < metrics(NOMINAL_OIC).fc_pp_n
    assert m.osc_freq_hz is not None
    assert m.contacts_in_window >= 3  # still impacts


# --------------------------------------------------------------------------------------
# Claim: the estimator of Eq. 20-21
# --------------------------------------------------------------------------------------
def test_finite_difference_estimator_tracks_the_impact_far_better_than_desired_or_commanded() -> (
    None
):
    modes = [EstimatorMode.FD1, EstimatorMode.FD2, EstimatorMode.DESIRED, EstimatorMode.COMMANDED]
    r = cs.simulate(replace(NOMINAL_MIC, duration=2.2), observers=modes)
    t_contact = cs.metrics(r).t_contact_s
    assert t_contact is not None
    impact = (r.t >= t_contact) & (r.t <= t_contact + 0.5)
    true = r.contact_force[impact]

    def rms_error(mode: EstimatorMode) -> float:
        return float(np.sqrt(np.mean((r.observers[mode.value][impact] - true) ** 2)))

    rms = {mode: rms_error(mode) for mode in modes}
    peak = float(np.max(np.abs(true)))
    assert rms[EstimatorMode.FD1] < 0.02 * peak  # 3.4 N against a 344 N impact
    assert rms[EstimatorMode.FD2] < 0.03 * peak
    for fd in (EstimatorMode.FD1, EstimatorMode.FD2):
        for other in (EstimatorMode.DESIRED, EstimatorMode.COMMANDED):
            assert rms[fd] < 0.15 * rms[other]


def test_mic_with_the_fd1_estimator_in_the_loop_behaves_as_with_the_exact_force() -> None:
    fd1 = cs.simulate(replace(NOMINAL_MIC, estimator=EstimatorMode.FD1, duration=3.0))
    exact = run(NOMINAL_MIC)
    n = len(fd1.t)
    assert np.max(np.abs(fd1.state[:, cs.X3] - exact.state[:n, cs.X3])) < 1e-4  # [m]
    assert np.max(np.abs(fd1.contact_force - exact.contact_force[:n])) < 1.0  # [N]
    assert np.max(np.abs(fd1.applied - exact.applied[:n])) < 1.0  # [N]


# --------------------------------------------------------------------------------------
# The command line
# --------------------------------------------------------------------------------------
ISSUE_KEYS = {
    "t_contact_s",
    "e_final_m",
    "fc_min_n",
    "fc_pp_n",
    "osc_freq_hz",
    "f_applied_max_n",
    "diverged",
}


def test_cli_json_prints_one_object_with_the_metrics(capsys: pytest.CaptureFixture[str]) -> None:
    assert cs.main(["--law", "oic", "--duration", "2", "--json", "--window", "1.8", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= ISSUE_KEYS
    assert out["law"] == "oic" and out["window_s"] == [1.8, 2.0]
    assert out["t_contact_s"] == pytest.approx(1.646, abs=0.01)
    assert out["diverged"] is False


CLI_BOTH_LAWS = ("--law", "mic,oic", "--duration", "0.5", "--json", "--plot")


def test_cli_runs_as_a_module_and_plots_mic_left_and_oic_right(tmp_path: Path) -> None:
    png = tmp_path / "fig4.png"
    done = subprocess.run(
        [sys.executable, "-m", "mic_controller.case_study", *CLI_BOTH_LAWS, str(png)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert set(out) == {"mic", "oic"} and set(out["mic"]) >= ISSUE_KEYS
    assert out["mic"]["t_contact_s"] is None  # not yet at 0.5 s
    assert png.stat().st_size > 20_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["--law", "pid"],
        ["--law", "mic,mic"],
        ["--kp", "-1"],
        ["--m-des", "0"],
        ["--kd", "nan"],
        ["--duration", "0"],
        ["--b2", "x"],
        ["--estimator", "magic"],
        ["--window", "8", "7"],
        ["--window", "1", "20"],
        ["--plot", "/no/such/dir/out.png"],
    ],
)
def test_cli_rejects_a_bad_argument_with_one_line_and_exit_status_2(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cs.main(argv)
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "error: argument" in lines[0]
