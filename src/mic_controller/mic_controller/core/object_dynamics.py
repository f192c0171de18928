"""The rigid manipulated object: M x'' + F_w = F_c + F_o + G F_e (paper Eq. 4a).

x'' = (a_G, alpha): acceleration of the centre of mass [m/s^2] and angular acceleration
[rad/s^2], both world frame. With world-frame angular velocity the mass matrix is
M = diag(m 1, I_world) with I_world = R I_body R^T, and F_w = (0, w x (I_world w)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from mic_controller.core.spatial import cross
from mic_controller.core.validation import FloatArray, as_finite_array, as_positive, as_spd_matrix

STANDARD_GRAVITY = np.array([0.0, 0.0, -9.80665])
_EYE3 = np.eye(3)


@dataclass(slots=True)
class ObjectTerms:
    """The terms of Eq. 4a at one object state: M, F_w and F_o (see :class:`RigidObject`).

    Computed once per control tick and shared by the contact estimator (Eq. 21) and the
    control law (Eq. 10).
    """

    mass_matrix: FloatArray
    nonlinear_wrench: FloatArray
    gravity_wrench: FloatArray


@dataclass(frozen=True)
class RigidObject:
    """Mass [kg], inertia about the centre of mass in the body frame [kg m^2], gravity [m/s^2]."""

    mass: float
    inertia_body: FloatArray
    gravity_world: FloatArray
    # M with its constant block m 1 filled in, for mass_matrix (the mass never changes).
    _mass_template: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        template = np.zeros((6, 6))
        template[:3, :3] = self.mass * _EYE3
        object.__setattr__(self, "_mass_template", template)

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
        return np.asarray(np.dot(rotation, self.inertia_body).dot(rotation.T), dtype=np.float64)

    def mass_matrix(self, rotation: FloatArray) -> FloatArray:
        """M (6x6) of Eq. 4a for world-frame twist coordinates."""
        return self._mass_matrix(self.inertia_world(rotation))

    def nonlinear_wrench(self, rotation: FloatArray, angular_velocity: FloatArray) -> FloatArray:
        """F_w = (0, w x (I_world w)) [N, N m], the velocity terms of Eq. 4a."""
        return self._nonlinear_wrench(self.inertia_world(rotation), angular_velocity)

    def terms(self, rotation: FloatArray, angular_velocity: FloatArray) -> ObjectTerms:
        """M, F_w and F_o at once: I_world is computed once for both M and F_w."""
        inertia = self.inertia_world(rotation)
        return ObjectTerms(
            self._mass_matrix(inertia),
            self._nonlinear_wrench(inertia, angular_velocity),
            self.gravity_wrench(),
        )

    def _mass_matrix(self, inertia_world: FloatArray) -> FloatArray:
        M = self._mass_template.copy()
        M[3:, 3:] = inertia_world
        return M

    @staticmethod
    def _nonlinear_wrench(inertia_world: FloatArray, angular_velocity: FloatArray) -> FloatArray:
        wrench = np.zeros(6)
        wrench[3:] = cross(angular_velocity, inertia_world.dot(angular_velocity))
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
