"""The rigid manipulated object: M x'' + F_w = F_c + F_o + G F_e (paper Eq. 4a).

x'' = (a_G, alpha): acceleration of the centre of mass [m/s^2] and angular acceleration
[rad/s^2], both world frame. With world-frame angular velocity the mass matrix is
M = diag(m 1, I_world) with I_world = R I_body R^T, and F_w = (0, w x (I_world w)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from mic_controller.core.spatial import cross
from mic_controller.core.validation import FloatArray, as_finite_array, as_positive, as_spd_matrix

STANDARD_GRAVITY = np.array([0.0, 0.0, -9.80665])


@dataclass(frozen=True)
class RigidObject:
    """Mass [kg], inertia about the centre of mass in the body frame [kg m^2], gravity [m/s^2]."""

    mass: float
    inertia_body: FloatArray
    gravity_world: FloatArray

    @classmethod
    def create(
        cls,
        mass: float,
        inertia_body: ArrayLike,
        gravity_world: ArrayLike = STANDARD_GRAVITY,
    ) -> RigidObject:
        """Validated object: mass > 0, inertia symmetric positive semidefinite (3x3 or diagonal)."""
        return cls(
            as_positive("object mass", mass),
            as_spd_matrix("object inertia_body", inertia_body, 3, allow_semidefinite=True),
            as_finite_array("gravity_world", gravity_world, (3,)),
        )

    def inertia_world(self, rotation: FloatArray) -> FloatArray:
        """I_world = R I_body R^T [kg m^2]."""
        return np.asarray(rotation @ self.inertia_body @ rotation.T, dtype=np.float64)

    def mass_matrix(self, rotation: FloatArray) -> FloatArray:
        """M (6x6) of Eq. 4a for world-frame twist coordinates."""
        M = np.zeros((6, 6))
        M[:3, :3] = self.mass * np.eye(3)
        M[3:, 3:] = self.inertia_world(rotation)
        return M

    def nonlinear_wrench(self, rotation: FloatArray, angular_velocity: FloatArray) -> FloatArray:
        """F_w = (0, w x (I_world w)) [N, N m], the velocity terms of Eq. 4a."""
        wrench = np.zeros(6)
        wrench[3:] = cross(angular_velocity, self.inertia_world(rotation) @ angular_velocity)
        return wrench

    def gravity_wrench(self) -> FloatArray:
        """F_o = (m g, 0) at the centre of mass [N, N m]: the known external forces of Eq. 4a."""
        wrench = np.zeros(6)
        wrench[:3] = self.mass * self.gravity_world
        return wrench

    def acceleration(
        self,
        rotation: FloatArray,
        angular_velocity: FloatArray,
        net_applied_wrench: FloatArray,
    ) -> FloatArray:
        """x'' = M^-1 (F_c + F_o + G F_e - F_w), given ``net_applied_wrench`` = F_c + F_o + G F_e."""
        M = self.mass_matrix(rotation)
        rhs = net_applied_wrench - self.nonlinear_wrench(rotation, angular_velocity)
        return np.asarray(np.linalg.solve(M, rhs), dtype=np.float64)
