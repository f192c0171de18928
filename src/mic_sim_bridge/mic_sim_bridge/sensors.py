"""Sensor noise and bias, seeded so that a run is repeatable bit for bit.

A wrist wrench is published as its sensor gives it: the world-frame wrench at the grasp point
for an arm without ``ft_sensor``, else the sensor's reading in its own frame
(:meth:`mic_sim_bridge.plants.multibody.MultibodyPlant.ft_readings`) plus that sensor's
constant ``ft_sensor.bias``. ``sensors``' wrench noise and ``wrench_force_bias`` are added to
either, in the frame it is published in (the sensor frame for a wrist sensor)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mic_controller.core.spatial import rotation_from_vector
from mic_controller.scenario import SensorSpec
from mic_sim_bridge.plants import ArmMeasurement, Measurement


class SensorNoise:
    """Adds the scenario's Gaussian noise and constant biases to a true :class:`Measurement`;
    ``ft_biases``: each arm's wrist-sensor bias (6, sensor frame; None for an arm without a
    sensor), added to its reading."""

    def __init__(self, spec: SensorSpec, ft_biases: Sequence[np.ndarray | None] = ()) -> None:
        self.spec = spec
        self.ft_biases = list(ft_biases)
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

    def apply(
        self, m: Measurement, ft_readings: Sequence[np.ndarray | None] | None = None
    ) -> Measurement:
        """The measurement as published: ``m`` with noise and biases, and each arm's wrist
        wrench replaced by its sensor's reading where ``ft_readings`` has one (plus the
        sensor's bias)."""
        if ft_readings is not None:
            m = self._wrist_sensors(m, ft_readings)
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

    def _wrist_sensors(self, m: Measurement, readings: Sequence[np.ndarray | None]) -> Measurement:
        arms = list(m.arms)
        biases = self.ft_biases + [None] * (len(arms) - len(self.ft_biases))
        for i, (reading, bias) in enumerate(zip(readings, biases, strict=True)):
            if reading is not None:
                a = arms[i]
                wrench = reading if bias is None else reading + bias
                arms[i] = ArmMeasurement(a.q, a.qdot, a.effort, wrench)
        return Measurement(
            arms, m.object_position, m.object_rotation, m.object_twist, m.contact_wrench
        )
