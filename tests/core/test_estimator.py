"""The contact-force estimator of Eq. 18-21 against a simulated rigid object hitting a wall."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mic_controller.core.estimator import (
    OBSERVER_GAIN,
    OBSERVER_P0,
    ContactEstimator,
    EstimatorMode,
    LowPass,
    ObjectSample,
)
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


# Mode observer: the momentum observer (core.estimator's docstring).
TUMBLER = RigidObject.create(2.0, np.diag([0.01, 0.02, 0.03]))
SPIN = np.array([0.5, 2.0, -1.0])  # [rad/s], world frame: the gyroscopic terms are large


def tumble(
    est: ContactEstimator,
    applied: Callable[[float], np.ndarray],
    contact: Callable[[float], np.ndarray],
    duration: float,
    twist: np.ndarray | None = None,
    t0: float = 0.0,
    sample_every: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Sample times and ``est``'s estimates of the 6-D object TUMBLER, RK4-integrated at
    0.1 ms between 1 ms samples under the wrist wrench ``applied`` (G F_e) and the contact
    wrench ``contact`` (both functions of time, held over each 1 ms interval at their value
    at its end, as a wrist sensor sampled at the end of the interval sees them); the estimator
    is given ``applied`` exactly, every ``sample_every`` samples."""
    obj = TUMBLER
    h, steps_per_sample = 1e-4, 10
    p, R = np.zeros(3), np.eye(3)
    x_dot = np.concatenate([np.zeros(3), SPIN]) if twist is None else twist.copy()
    times, estimates = [], []
    for k in range(round(duration / DT) + 1):
        t = t0 + k * DT
        if k % sample_every == 0:
            sample = ObjectSample(t, p.copy(), R.copy(), x_dot.copy())
            times.append(t)
            estimates.append(est.estimate(sample, applied(t), np.zeros(6), np.zeros(6)))
        net = applied(t + DT) + contact(t + DT) + obj.gravity_wrench()
        for _ in range(steps_per_sample):  # RK4 on the twist, exponential map on R
            k1 = obj.acceleration(R, x_dot[3:], net)
            k2 = obj.acceleration(R, x_dot[3:] + 0.5 * h * k1[3:], net)
            k3 = obj.acceleration(R, x_dot[3:] + 0.5 * h * k2[3:], net)
            k4 = obj.acceleration(R, x_dot[3:] + h * k3[3:], net)
            new = x_dot + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            R = rotation_from_vector(0.5 * h * (x_dot[3:] + new[3:])) @ R
            p = p + 0.5 * h * (x_dot[:3] + new[:3])
            x_dot = new
    return np.array(times), np.array(estimates)


def holding(t: float) -> np.ndarray:
    """The arms hold the tumbler's weight."""
    return -TUMBLER.gravity_wrench()


CONTACT = np.array([1.0, -2.0, 3.0, 0.05, -0.02, 0.04])  # [N, N m]
STEP_AT = 0.05  # [s]: the contact acts from the interval after this sample


def stepped_contact(t: float) -> np.ndarray:
    return CONTACT if t > STEP_AT + 0.5 * DT else np.zeros(6)


def test_the_observers_step_response_is_the_first_order_filters() -> None:
    """A contact wrench switched on (force and moment, on a spinning object): r is F_c through
    K_O / (s + K_O): the discrete response 1 - (1 - K_O dt)^k to the integration's error,
    1 - exp(-K_O t) to within K_O dt / 5 (the docstring's bound), zero before the step. (The
    integration's error: ~1e-5 N m of angular momentum drift, the exponential map's.)"""
    assert ContactEstimator(TUMBLER, "observer").observer_gain == 200.0  # the documented default
    K = 50.0  # K_O dt = 0.05: within the docstring's bound
    est = ContactEstimator(TUMBLER, "observer", observer_gain=K)
    t, r = tumble(est, holding, stepped_contact, 0.3)
    k = np.round((t - STEP_AT) / DT)
    after = k > 0
    np.testing.assert_allclose(r[~after], 0.0, atol=2e-5)
    discrete = (1.0 - (1.0 - K * DT) ** k[after])[:, None] * CONTACT
    np.testing.assert_allclose(r[after], discrete, rtol=0.0, atol=2e-5)
    continuous = (1.0 - np.exp(-K * (t[after] - STEP_AT)))[:, None] * CONTACT
    assert np.max(np.abs(r[after] - continuous) / np.abs(CONTACT)) < K * DT / 5 + 2e-3
    # one time constant after the step: 1 - 1/e of the way
    at_tau = int(np.argmin(np.abs(t - STEP_AT - 1.0 / K)))
    np.testing.assert_allclose(r[at_tau], (1.0 - np.exp(-1.0)) * CONTACT, rtol=0.02)


@pytest.mark.parametrize("gain", [20.0, 200.0])
def test_the_observer_converges_to_the_exact_contact_wrench(gain: float) -> None:
    """With exact measurements the observer converges to the contact wrench mode exact is
    given (Eq. 21's signs), with time constant 1 / K_O, whatever the gain."""
    constant = lambda t: CONTACT  # noqa: E731
    est = ContactEstimator(TUMBLER, "observer", observer_gain=gain)
    t, r = tumble(est, holding, constant, 12.0 / gain)
    exact = ContactEstimator(TUMBLER, "exact").estimate(
        ObjectSample(0.0, np.zeros(3), np.eye(3), np.zeros(6)),
        np.zeros(6),
        np.zeros(6),
        np.zeros(6),
        CONTACT,
    )
    np.testing.assert_allclose(r[-1], exact, rtol=0.0, atol=1e-4)
    # the error decays as (1 - K_O dt)^k ~ exp(-K_O t) from the first sample, where r = 0
    k = np.arange(len(t))
    decay = (1.0 - gain * DT) ** k
    np.testing.assert_allclose(np.abs(r - CONTACT), np.outer(decay, np.abs(CONTACT)), atol=2e-5)


def test_the_observer_sees_no_contact_on_a_free_object_that_accelerates_and_tumbles() -> None:
    """No contact, varying wrist wrenches, the object turning through 150 degrees at up to
    5 rad/s: r stays ~0 (what is left is the rectangle rule on the varying wrench). The world
    angular momentum R I_body R^T w is what makes it so: with I_body w, or without the
    gyroscopic term, the moment estimate is ~0.2 N m."""
    varying = np.array([2.0, 1.0, -1.0, 0.05, 0.03, -0.04])

    def applied(t: float) -> np.ndarray:
        wave = np.array([np.sin(3 * t), np.cos(2 * t), np.sin(t), np.sin(4 * t), np.cos(3 * t)])
        return holding(t) + varying * np.append(wave, np.sin(2 * t))

    twist = np.concatenate([[0.1, 0.0, 0.0], SPIN])
    est = ContactEstimator(TUMBLER, "observer")
    _, r = tumble(est, applied, lambda t: np.zeros(6), 1.0, twist)
    assert np.abs(r[:, :3]).max() < 5e-3  # [N]: 3 N/s of wrench change x dt / 2
    assert np.abs(r[:, 3:]).max() < 5e-4  # [N m]


def test_the_observer_restarts_on_reset_and_when_time_goes_back() -> None:
    """After reset() or a sample not later than the last (a restarted sensor stream), p_0 is
    the next sample: r is zero there and rises as from a new start, with no kick from the
    momentum the object had when the stream stopped."""
    constant = lambda t: CONTACT  # noqa: E731
    K = OBSERVER_GAIN
    est = ContactEstimator(TUMBLER, "observer")
    tumble(est, holding, constant, 0.2)
    est.reset()
    np.testing.assert_array_equal(est.observer_state[OBSERVER_P0:], 0.0)
    fast = np.array([0.3, -0.2, 0.1, 1.0, -3.0, 2.0])  # another state than before the reset
    _, r = tumble(est, holding, constant, 0.1, fast, t0=5.0)
    np.testing.assert_array_equal(r[0], 0.0)
    np.testing.assert_allclose(r[20], (1.0 - (1.0 - K * DT) ** 20) * CONTACT, atol=5e-5)
    # time back to 0: the history and the observer restart, as after reset()
    _, r_back = tumble(est, holding, constant, 0.1, fast, t0=0.0)
    np.testing.assert_array_equal(r_back[0], 0.0)
    np.testing.assert_allclose(r_back, r, atol=1e-12)


def test_a_gap_longer_than_the_time_constant_gives_the_mean_contact_over_it() -> None:
    """Samples 30 ms apart (K_O dt = 6) while a contact comes on 10 ms before the end of a
    gap: r is the mean contact wrench over each gap (K_O dt = 1, fd1's difference of the
    momentum), a third of it and then all of it, not the forward-Euler step's overshoot
    (twice the contact)."""
    est = ContactEstimator(TUMBLER, "observer")
    t, r = tumble(est, holding, stepped_contact, 0.15, sample_every=30)
    np.testing.assert_allclose(t[:3], [0.0, 0.03, 0.06])
    np.testing.assert_allclose(r[1], 0.0, atol=2e-5)
    np.testing.assert_allclose(r[2], CONTACT / 3.0, atol=2e-5)  # on for 10 of the 30 ms
    np.testing.assert_allclose(r[3:], np.tile(CONTACT, (len(r) - 3, 1)), atol=2e-5)


def test_the_observers_noise_is_the_documented_fraction_of_fd1s() -> None:
    """At rest against a constant contact, with white noise on the twist (sigma_v) and on the
    net wrist wrench (sigma_F): the observer's noise is K_O m sigma_v sqrt(2 / (2 - a)) and
    sigma_F sqrt(a / (2 - a)) (a = K_O dt) added in quadrature, ~0.5 N here (fd1: ~3 N)."""
    rng = np.random.default_rng(5)
    sigma_v, sigma_F, n = 1e-3, 0.7, 20000
    obj = TUMBLER
    applied = -obj.gravity_wrench() - CONTACT  # at rest: the arms balance weight and contact
    estimates = {mode: ContactEstimator(obj, mode) for mode in ("observer", "fd1")}
    errors: dict[str, list[np.ndarray]] = {mode: [] for mode in estimates}
    for k in range(n):
        sample = ObjectSample(k * DT, np.zeros(3), np.eye(3), sigma_v * rng.normal(size=6))
        net = applied + sigma_F * rng.normal(size=6)
        for mode, est in estimates.items():
            errors[mode].append(est.estimate(sample, net, np.zeros(6), np.zeros(6)) - CONTACT)
    observed = np.array(errors["observer"][1000:])
    fd1 = np.array(errors["fd1"][1000:])
    a = OBSERVER_GAIN * DT
    velocity_part = OBSERVER_GAIN * obj.mass * sigma_v * np.sqrt(2.0 / (2.0 - a))
    predicted = np.hypot(velocity_part, sigma_F * np.sqrt(a / (2.0 - a)))
    np.testing.assert_allclose(observed[:, :3].std(axis=0), predicted, rtol=0.1)
    assert np.abs(observed.mean(axis=0)).max() < 0.05  # unbiased
    assert observed[:, :3].std() < 0.2 * fd1[:, :3].std()


def test_bad_observer_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="observer_gain must be finite and > 0"):
        ContactEstimator(TUMBLER, "observer", observer_gain=0.0)
    with pytest.raises(ValueError, match="observer_gain must be at most the sample rate"):
        ContactEstimator(TUMBLER, "observer", observer_gain=300.0, sample_rate_hz=250.0)
    ContactEstimator(TUMBLER, "observer", observer_gain=250.0, sample_rate_hz=250.0)
    ContactEstimator(TUMBLER, "fd1", observer_gain=0.0)  # read in mode observer only
    with pytest.raises(ValueError, match="no acceleration"):
        ContactEstimator(TUMBLER, "observer").begin(
            ObjectSample(0.0, np.zeros(3), np.eye(3), np.zeros(6)), np.zeros(6), np.zeros(6)
        )


def test_a_filter_after_the_observer_filters_its_output_not_its_state() -> None:
    """The observer's own r_{k-1} is the unfiltered one: a filtered observer's state is the
    unfiltered observer's, and its output that state's r through the low-pass."""
    constant = lambda t: CONTACT  # noqa: E731
    plain = ContactEstimator(TUMBLER, "observer")
    filtered = ContactEstimator(TUMBLER, "observer", filter_cutoff_hz=20.0)
    _, r = tumble(plain, holding, constant, 0.1)
    _, r_filtered = tumble(filtered, holding, constant, 0.1)
    np.testing.assert_array_equal(filtered.observer_state, plain.observer_state)
    lp = LowPass(20.0, 1000.0, 2)
    np.testing.assert_allclose(r_filtered, [lp(x) for x in r], atol=1e-12)
