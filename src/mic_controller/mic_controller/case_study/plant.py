"""The plant of the case study (Fig. 1 of the paper): three masses, two springs, a wall, a filter.

The plant is a chain along the world x axis:

    F1 -> [m1] -k1,b1- [m2] -k2,b2- [m3] | wall at x_w

- m1 = 100 kg, the manipulator, is what the actuator pushes and what the encoder measures;
- m2 = 20 kg, the end-effector, behind the k1/b1 flexibility of the arm (20 Hz, delta = 0.2);
- m3 = 10 kg, the object, behind the k2/b2 flexibility (object, RCC, force sensor);
- the wall: f_c = k_w (x_w - x3) when x3 > x_w, else 0 (Eq. 23);
- the commanded force reaches m1 through the actuator filter of Eq. 22.

Eq. 22 in the paper's OCR reads w0^2 / (s^2 + 2 w0 s + w0^2), which would be a critically
damped pair, but the text calls it a "second-order Butterworth low-pass": the 2nd-order
Butterworth is H(s) = w0^2 / (s^2 + sqrt(2) w0 s + w0^2) (poles at w0 e^{+-j 3 pi / 4},
damping ratio 1/sqrt(2)); a radical sign is the kind of glyph OCR drops. We use the
Butterworth (``Plant.filter_zeta = 1/sqrt(2)``); ``filter_zeta = 1`` gives the literal reading.

This module holds the state layout (``X1 .. FDOT``), the parameters (:class:`Plant`), the
forces (contact, wrist sensor) and the equations of motion, as z' and as the matrix of the
affine system per contact mode that :mod:`~mic_controller.case_study.propagation` integrates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mic_controller.core.validation import FloatArray

# Plant state z (8): x1, x2, x3 [m], x1', x2', x3' [m/s], F1 applied [N], F1 applied' [N/s].
X1, X2, X3, V1, V2, V3, F, FDOT = range(8)
N_STATE = 8
# The exact integrator's extended state: z, a constant 1 (spring free lengths, wall), and
# the held command u [N] (zero-order hold: constant over a control period).
ONE, U = 8, 9
N_EXT = 10


@dataclass(frozen=True)
class Plant:
    """The physical system of Sec. IV, as the paper gives it.

    Masses [kg], stiffnesses [N/m], dampings [N s/m]; ``l1``, ``l2`` [m] are the free lengths
    of k1 and k2 (x2 - x1 and x3 - x2 at the initial condition, where both springs are free);
    ``x_w`` [m] the wall, ``k_w`` [N/m] its stiffness (Eq. 23); ``omega0`` [rad/s] and
    ``filter_zeta`` the actuator filter (Eq. 22), ``filtered=False`` applies the command
    directly; ``initial`` = (x1, x2, x3 [m], x1', x2', x3' [m/s]).
    """

    m1: float = 100.0
    m2: float = 20.0
    m3: float = 10.0
    k1: float = 2.6e5
    b1: float = 325.0
    k2: float = 2.0e4
    b2: float = 100.0
    x_w: float = 0.7
    k_w: float = 1.0e5
    l1: float = 0.1
    l2: float = 0.11
    omega0: float = 30.0
    filter_zeta: float = 1.0 / math.sqrt(2.0)
    filtered: bool = True
    initial: tuple[float, float, float, float, float, float] = (-0.2, -0.1, 0.01, 0.0, 0.0, 0.0)

    def initial_state(self) -> FloatArray:
        """z(0) (8): the paper's initial condition, the filter at rest."""
        z = np.zeros(N_STATE)
        z[:6] = self.initial
        return z


def contact_force(x3: float, plant: Plant, in_contact: bool) -> float:
    """f_c [N] on the object (Eq. 23): k_w (x_w - x3) in contact, else 0 (negative: it pushes back)."""
    return plant.k_w * (plant.x_w - x3) if in_contact else 0.0


def sensor_force(z: FloatArray, plant: Plant) -> float:
    """The force [N] the end-effector applies on the object: the k2/b2 spring-damper, which the
    wrist force sensor measures (positive pushes the object towards +x)."""
    return float(plant.k2 * (z[X2] + plant.l2 - z[X3]) + plant.b2 * (z[V2] - z[V3]))


def plant_derivative(z: FloatArray, command: float, plant: Plant, in_contact: bool) -> FloatArray:
    """z' of the plant for the held command ``command`` [N] (the filter's input).

    m1 x1'' = F1 + k1 (x2 - x1 - l1) + b1 (x2' - x1')
    m2 x2'' = -k1 (x2 - x1 - l1) - b1 (x2' - x1') - f_e
    m3 x3'' = f_e + f_c                                         (f_c of Eq. 23)
    F1'' = w0^2 (u - F1) - 2 zeta w0 F1'                        (Eq. 22: Butterworth for zeta = 1/sqrt 2)

    with f_e = k2 (x2 + l2 - x3) + b2 (x2' - x3') and F1 the filter output (or u itself when
    the plant is not filtered).
    """
    p = plant
    f_k1 = p.k1 * (z[X2] - z[X1] - p.l1) + p.b1 * (z[V2] - z[V1])
    f_e = sensor_force(z, p)
    applied = z[F] if p.filtered else command
    dz = np.empty(N_STATE)
    dz[X1:V1] = z[V1:F]
    dz[V1] = (applied + f_k1) / p.m1
    dz[V2] = (-f_k1 - f_e) / p.m2
    dz[V3] = (f_e + contact_force(float(z[X3]), p, in_contact)) / p.m3
    dz[F] = z[FDOT]
    dz[FDOT] = p.omega0**2 * (command - z[F]) - 2.0 * p.filter_zeta * p.omega0 * z[FDOT]
    return dz


def extended_matrix(plant: Plant, in_contact: bool) -> FloatArray:
    """A_ext (10 x 10) with y' = A_ext y for y = (z, 1, u) and u held: the plant is affine in
    (z, u) in each contact mode, so the columns are exact differences of :func:`plant_derivative`."""
    base = np.zeros(N_STATE)
    f0 = plant_derivative(base, 0.0, plant, in_contact)
    A = np.zeros((N_EXT, N_EXT))
    for j in range(N_STATE):
        unit = np.zeros(N_STATE)
        unit[j] = 1.0
        A[:N_STATE, j] = plant_derivative(unit, 0.0, plant, in_contact) - f0
    A[:N_STATE, ONE] = f0
    A[:N_STATE, U] = plant_derivative(base, 1.0, plant, in_contact) - f0
    return A
