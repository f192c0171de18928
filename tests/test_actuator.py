"""The simulator's actuator models (mic_sim_bridge.actuator), against closed forms."""

from __future__ import annotations

import math

import numpy as np

from mic_sim_bridge.actuator import ButterworthActuator, DirectActuator


def butterworth_step_response(w0: float, t: np.ndarray) -> np.ndarray:
    """Unit step response of w0^2 / (s^2 + sqrt(2) w0 s + w0^2) (damping ratio 1/sqrt(2))."""
    zeta = 1.0 / math.sqrt(2.0)
    wd = w0 * math.sqrt(1.0 - zeta * zeta)
    decay = np.exp(-zeta * w0 * t)
    return 1.0 - decay * (np.cos(wd * t) + zeta / math.sqrt(1.0 - zeta * zeta) * np.sin(wd * t))


def test_the_butterworth_follows_its_step_response_at_every_physics_step() -> None:
    """The zero-order-hold discretisation is exact for a held command: each joint's output at
    the k-th step is the continuous response at k dt, whatever its command's size."""
    w0, dt, steps = 30.0, 5e-5, 4000
    actuator = ButterworthActuator(w0, dt, 3)
    command = np.array([300.0, -2.5, 0.0])
    out = np.array([actuator.step(command) for _ in range(steps)])
    expected = butterworth_step_response(w0, dt * np.arange(1, steps + 1))
    np.testing.assert_allclose(out, expected[:, None] * command, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(actuator.applied, out[-1])


def test_reset_to_an_effort_starts_at_rest_there() -> None:
    """reset(applied): the output at ``applied`` and its rate zero, so holding that command
    keeps it (the filter's gain at rest is 1); reset() starts from zero again."""
    actuator = ButterworthActuator(30.0, 1e-3, 2)
    actuator.step(np.array([50.0, -20.0]))
    actuator.reset(np.array([5.0, -1.0]))
    assert actuator.applied.tolist() == [5.0, -1.0]
    for _ in range(200):
        held = actuator.step(np.array([5.0, -1.0]))
    np.testing.assert_allclose(held, [5.0, -1.0], rtol=1e-12)
    actuator.reset()
    assert actuator.step(np.zeros(2)).tolist() == [0.0, 0.0]
    returned = actuator.step_values([1.0, 1.0])
    returned[0] = 1e9  # the caller's list, not the filter's state
    assert actuator.applied.tolist()[0] < 1.0


def test_the_direct_actuator_applies_the_command() -> None:
    actuator = DirectActuator(2)
    assert actuator.step(np.array([1.5, -2.0])).tolist() == [1.5, -2.0]
    assert actuator.step_values([3.0, 4.0]) == [3.0, 4.0]
    assert actuator.applied.tolist() == [3.0, 4.0]
