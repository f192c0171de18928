"""The designated impedance: M_des e'' + k_d e' + k_p e = -F_c (Eq. 5; Eq. 14 per end-effector)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from mic_controller.core.validation import FloatArray, as_finite_array, as_spd_matrix


@dataclass(frozen=True)
class ImpedanceGains:
    """Desired mass ``m_des`` [kg, kg m^2], damping ``k_d`` [N s/m, N m s/rad] and stiffness
    ``k_p`` [N/m, N m/rad], each 6x6 over (translation, rotation).

    ``m_des`` must be symmetric positive definite; ``k_d`` and ``k_p`` symmetric positive
    semidefinite (a zero stiffness is a pure damper). Build with :meth:`from_values`.
    """

    m_des: FloatArray
    k_d: FloatArray
    k_p: FloatArray
    m_des_inv: FloatArray = field(repr=False)

    @classmethod
    def from_values(
        cls,
        m_des: ArrayLike,
        k_d: ArrayLike,
        k_p: ArrayLike,
        size: int = 6,
    ) -> ImpedanceGains:
        """Gains from scalars (times identity), diagonals or full matrices; validated."""
        m = as_spd_matrix("m_des", m_des, size)
        d = as_spd_matrix("k_d", k_d, size, allow_semidefinite=True)
        k = as_spd_matrix("k_p", k_p, size, allow_semidefinite=True)
        return cls(m, d, k, np.asarray(np.linalg.inv(m), dtype=np.float64))

    def commanded_acceleration(
        self,
        accel_des: FloatArray,
        error: FloatArray,
        error_rate: FloatArray,
        contact_wrench: FloatArray | None = None,
    ) -> FloatArray:
        """x_cmd'' = x_des'' + M_des^-1 (k_d e' + k_p e + F_c) (Eq. 19; the bracket of Eq. 10 and 15).

        Imposing x'' = x_cmd'' gives exactly the impedance of Eq. 5:
        M_des e'' + k_d e' + k_p e = -F_c. ``contact_wrench`` None: F_c = 0.
        """
        feedback = self.k_d.dot(error_rate) + self.k_p.dot(error)
        if contact_wrench is not None:
            feedback += contact_wrench
        accel: FloatArray = accel_des + self.m_des_inv.dot(feedback)
        return accel


def check_wrench(name: str, value: ArrayLike) -> FloatArray:
    """A finite 6-vector wrench (force [N], moment [N m])."""
    return as_finite_array(name, value, (6,))
