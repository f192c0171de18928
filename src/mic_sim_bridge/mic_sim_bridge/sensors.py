"""Sensor noise and bias, seeded so that a run is repeatable bit for bit."""

from __future__ import annotations

import numpy as np

from mic_controller.core.spatial import rotation_from_vector
from mic_controller.scenario import SensorSpec
from mic_sim_bridge.plants import ArmMeasurement, Measurement


class SensorNoise:
    """Adds the scenario's Gaussian noise and constant biases to a true :class:`Measurement`."""

    def __init__(self, spec: SensorSpec) -> None:
        self.spec = spec
        self._rng = np.random.default_rng(spec.seed)
        self.enabled = any(
            value > 0.0
            for value in (
                spec.joint_position_noise,
                spec.joint_velocity_noise,
                spec.wrench_force_noise,
                spec.wrench_torque_noise,
                spec.object_position_noise,
                spec.object_orientation_noise,
                spec.object_velocity_noise,
            )
        ) or bool(np.any(spec.wrench_force_bias))

    def _noise(self, std: float, shape: tuple[int, ...]) -> np.ndarray:
        return self._rng.normal(0.0, std, shape) if std > 0.0 else np.zeros(shape)

    def apply(self, m: Measurement) -> Measurement:
        if not self.enabled:
            return m
        s = self.spec
        arms = []
        for arm in m.arms:
            n = arm.q.shape
            wrench = arm.wrench_on_object.copy()
            wrench[:3] += s.wrench_force_bias + self._noise(s.wrench_force_noise, (3,))
            wrench[3:] += self._noise(s.wrench_torque_noise, (3,))
            arms.append(
                ArmMeasurement(
                    arm.q + self._noise(s.joint_position_noise, n),
                    arm.qdot + self._noise(s.joint_velocity_noise, n),
                    arm.effort,
                    wrench,
                )
            )
        twist = m.object_twist + self._noise(s.object_velocity_noise, (6,))
        rotation = (
            rotation_from_vector(self._noise(s.object_orientation_noise, (3,))) @ m.object_rotation
        )
        return Measurement(
            arms,
            m.object_position + self._noise(s.object_position_noise, (3,)),
            rotation,
            twist,
            m.contact_wrench,
        )
