"""The plant of the case study: the actuator filter (Eq. 22) and the initial condition."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mic_controller import case_study as cs
from mic_controller.case_study import Plant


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
