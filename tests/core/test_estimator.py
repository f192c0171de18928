"""The contact-force estimator of Eq. 18-21 against a simulated rigid object hitting a wall."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mic_controller.core.estimator import ContactEstimator, EstimatorMode, LowPass, ObjectSample
from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.spatial import rotation_from_vector

MASS = 10.0
K_WALL, B_WALL, X_WALL = 1e5, 50.0, 0.05
DT = 1e-3  # the paper's 1 ms sampling


def pushing_force(t: float) -> float:
    """What the end-effectors apply [N]: a push towards the wall, with a ripple."""
    return 60.0 + 20.0 * np.sin(7.0 * t)


def wall_force(x: float, v: float) -> float:
    """Penalty contact (Eq. 23 with a little damping), pushing back (negative x) when x > X_WALL."""
    if x <= X_WALL:
        return 0.0
    return min(0.0, -K_WALL * (x - X_WALL) - B_WALL * v)


def simulate_impact(duration: float = 0.6) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sampled (t, x, v, true contact force) of the 1-D rigid object pushed into the wall."""

    def rhs(t: float, y: np.ndarray) -> list[float]:
        return [y[1], (pushing_force(t) + wall_force(y[0], y[1])) / MASS]

    t = np.arange(0.0, duration, DT)
    sol = solve_ivp(
        rhs,
        (0.0, duration),
        [0.0, 0.0],
        t_eval=t,
        method="LSODA",
        max_step=2e-5,
        rtol=1e-10,
        atol=1e-12,
    )
    x, v = sol.y
    fc = np.array([wall_force(a, b) for a, b in zip(x, v, strict=True)])
    return t, x, v, fc


def run_estimator(mode: str, t: np.ndarray, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    obj = RigidObject.create(MASS, np.eye(3) * 0.01, gravity_world=np.zeros(3))
    est = ContactEstimator(obj, mode)
    estimates = np.zeros(len(t))
    commanded_last = np.zeros(6)
    for k in range(len(t)):
        sample = ObjectSample(
            t[k], np.array([x[k], 0, 0]), np.eye(3), np.array([v[k], 0, 0, 0, 0, 0])
        )
        push = np.array([pushing_force(t[k]), 0, 0, 0, 0, 0])
        # What a controller unaware of the wall plans and commands: follow the push alone.
        desired = push / MASS
        estimates[k] = est.estimate(sample, push, desired, commanded_last)[0]
        commanded_last = desired
    return estimates


@pytest.fixture(scope="module")
def impact() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return simulate_impact()


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a * a)))


def test_the_simulated_object_does_hit_the_wall(impact: tuple[np.ndarray, ...]) -> None:
    _, x, _, fc = impact
    assert fc.min() < -300.0  # an impact well above the pushing force
    assert x.max() > X_WALL


@pytest.mark.parametrize("mode", ["fd1", "fd2", "fd3"])
def test_finite_differences_recover_the_contact_force_during_the_impact(
    impact: tuple[np.ndarray, ...], mode: str
) -> None:
    t, x, v, fc = impact
    estimate = run_estimator(mode, t, x, v)
    in_contact = fc < 0.0
    error = estimate[3:] - fc[3:]
    # Within a few percent of the impact peak, although the contact lasts only a few samples' worth of curvature.
    assert rms(error[in_contact[3:]]) < 0.1 * abs(fc.min())
    assert np.abs(error).max() < 0.3 * abs(fc.min())
    peak = int(np.argmin(fc))
    assert estimate[peak] == pytest.approx(fc[peak], rel=0.15)


def test_eq_20_is_far_better_than_the_desired_or_commanded_acceleration(
    impact: tuple[np.ndarray, ...],
) -> None:
    t, x, v, fc = impact
    errors = {
        mode: rms(run_estimator(mode, t, x, v)[3:] - fc[3:])
        for mode in ("fd1", "desired", "commanded")
    }
    assert errors["fd1"] < 0.1 * errors["desired"]
    assert errors["fd1"] < 0.1 * errors["commanded"]
    # Using the desired or commanded acceleration sees no contact at all here: the estimate is ~0.
    assert errors["desired"] > 0.5 * rms(fc)


def test_fd1_recovers_a_contact_moment_on_a_tumbling_object() -> None:
    """6-D: a constant contact wrench (force and moment) on a spinning box, RK4-integrated."""
    obj = RigidObject.create(2.0, np.diag([0.01, 0.02, 0.03]))
    contact = np.array([1.0, -2.0, 3.0, 0.05, -0.02, 0.04])
    applied = -obj.gravity_wrench()  # the arms hold the weight; net = contact
    h, steps_per_sample = 1e-4, 10
    p, R, twist = np.zeros(3), np.eye(3), np.array([0.0, 0.0, 0.0, 0.5, 2.0, -1.0])

    def derivative(R: np.ndarray, twist: np.ndarray) -> np.ndarray:
        return obj.acceleration(R, twist[3:], contact + obj.gravity_wrench() + applied)

    est = ContactEstimator(obj, EstimatorMode.FD1)
    errors = []
    for k in range(60):
        sample = ObjectSample(k * h * steps_per_sample, p.copy(), R.copy(), twist.copy())
        estimate = est.estimate(sample, applied, np.zeros(6), np.zeros(6))
        if k >= 2:
            errors.append(np.abs(estimate - contact).max())
        for _ in range(steps_per_sample):  # RK4 on the twist, exponential map on R
            k1 = derivative(R, twist)
            k2 = derivative(R, twist + 0.5 * h * k1)
            k3 = derivative(R, twist + 0.5 * h * k2)
            k4 = derivative(R, twist + h * k3)
            new_twist = twist + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            R = rotation_from_vector(0.5 * h * (twist[3:] + new_twist[3:])) @ R
            p = p + 0.5 * h * (twist[:3] + new_twist[:3])
            twist = new_twist
    # Backward differences lag by dt/2: the error is what the gyroscopic change over 0.5 ms makes.
    assert max(errors) < 2e-3


def test_exact_mode_passes_the_given_wrench_and_needs_it() -> None:
    obj = RigidObject.create(1.0, np.eye(3) * 0.01)
    est = ContactEstimator(obj, "exact")
    sample = ObjectSample(0.0, np.zeros(3), np.eye(3), np.zeros(6))
    wrench = np.arange(6.0)
    np.testing.assert_array_equal(
        est.estimate(sample, np.zeros(6), np.zeros(6), np.zeros(6), wrench), wrench
    )
    with pytest.raises(ValueError, match="needs contact_wrench_exact"):
        est.estimate(sample, np.zeros(6), np.zeros(6), np.zeros(6), None)


def test_the_low_pass_filter_smooths_noise_without_a_start_transient() -> None:
    lp = LowPass(cutoff_hz=20.0, sample_rate_hz=1000.0, order=2)
    rng = np.random.default_rng(0)
    out = np.array([lp(np.array([5.0 + rng.normal(0.0, 1.0)]))[0] for _ in range(2000)])
    assert abs(out[0] - 5.0) < 1.5  # starts at the first sample, not at zero
    assert np.std(out[500:]) < 0.35  # 20 Hz of a 500 Hz white-noise band: ~0.2 of the std


def test_bad_estimator_settings_are_refused() -> None:
    obj = RigidObject.create(1.0, np.eye(3) * 0.01)
    with pytest.raises(ValueError, match="estimator mode must be one of"):
        ContactEstimator(obj, "magic")
    with pytest.raises(ValueError, match="cutoff_hz must be below half the sample rate"):
        ContactEstimator(obj, "fd1", filter_cutoff_hz=600.0, sample_rate_hz=1000.0)


def test_given_object_terms_give_the_estimate_the_estimator_computes() -> None:
    obj = RigidObject.create(2.0, np.diag([0.01, 0.02, 0.03]))
    rng = np.random.default_rng(3)
    own, given = ContactEstimator(obj, "fd1"), ContactEstimator(obj, "fd1")
    for k in range(5):
        R, twist = rotation_from_vector(rng.normal(size=3)), rng.normal(size=6)
        sample = ObjectSample(1e-3 * k, rng.normal(size=3), R, twist)
        net = rng.normal(size=6)
        np.testing.assert_array_equal(
            given.estimate(sample, net, np.zeros(6), np.zeros(6), None, obj.terms(R, twist[3:])),
            own.estimate(sample, net, np.zeros(6), np.zeros(6)),
        )
