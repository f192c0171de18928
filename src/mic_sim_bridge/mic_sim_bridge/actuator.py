"""Actuator dynamics between the commanded and the applied joint effort (paper Eq. 22)."""

from __future__ import annotations

import math

import numpy as np


class ButterworthActuator:
    """Second-order Butterworth low-pass per joint: F_applied / F_cmd = w0^2 / (s^2 + sqrt(2) w0 s + w0^2).

    The continuous filter is discretised exactly for a command held constant over each
    physics step (zero-order hold, scipy's ``cont2discrete``), so the applied effort is the
    filter's output sampled at the physics rate. The OCR of the paper's Eq. 22 reads
    ``s^2 + 2 w0 s + w0^2`` (critically damped); a 2nd-order Butterworth has damping ratio
    1/sqrt(2), which is what the paper names, so that is what is built here.
    """

    def __init__(self, cutoff_rad_s: float, step_s: float, size: int) -> None:
        # Imported here, not at the top: scipy.signal (with the scipy.stats it pulls in) is over
        # a second of sim_node's start-up, and only a scenario with actuator dynamics needs it.
        from scipy import signal  # noqa: PLC0415

        w0 = float(cutoff_rad_s)
        A = np.array([[0.0, 1.0], [-w0 * w0, -math.sqrt(2.0) * w0]])
        B = np.array([[0.0], [w0 * w0]])
        C = np.array([[1.0, 0.0]])
        Ad, Bd, _, _, _ = signal.cont2discrete((A, B, C, np.zeros((1, 1))), step_s, method="zoh")
        self._Ad = np.asarray(Ad)
        self._Bd = np.asarray(Bd)[:, 0]
        self._state = np.zeros((size, 2))  # per joint: (output, output rate)

    @property
    def applied(self) -> np.ndarray:
        """The effort the actuator applies now [N m or N]."""
        return self._state[:, 0].copy()

    def reset(self, applied: np.ndarray | None = None) -> None:
        self._state[:] = 0.0
        if applied is not None:
            self._state[:, 0] = applied

    def step(self, command: np.ndarray) -> np.ndarray:
        """Advance one physics step with ``command`` held; return the applied effort after it."""
        self._state = self._state @ self._Ad.T + command[:, None] * self._Bd[None, :]
        return self._state[:, 0].copy()


class DirectActuator:
    """No actuator dynamics: the applied effort is the command."""

    def __init__(self, size: int) -> None:
        self._applied = np.zeros(size)

    @property
    def applied(self) -> np.ndarray:
        return self._applied.copy()

    def reset(self, applied: np.ndarray | None = None) -> None:
        self._applied[:] = 0.0 if applied is None else applied

    def step(self, command: np.ndarray) -> np.ndarray:
        self._applied[:] = command
        return self._applied.copy()


Actuator = ButterworthActuator | DirectActuator
