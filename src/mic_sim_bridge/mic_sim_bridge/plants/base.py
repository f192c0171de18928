"""What every plant shares: the :class:`Plant` interface, the :class:`Measurement` it
returns, :class:`PlantError`, and the actuator a scenario puts between the commanded and the
applied effort.

Every vector is in the world frame; wrenches are (force [N], moment [N m]); joint positions
[rad or m] and efforts [N m or N] are in the scenario's joint order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mic_controller.scenario import Scenario
from mic_sim_bridge.actuator import Actuator, ButterworthActuator, DirectActuator


class PlantError(ValueError):
    """A scenario the simulator cannot build (the message names the cause)."""


@dataclass
class ArmMeasurement:
    q: np.ndarray  # joint positions, scenario joint order [rad or m]
    qdot: np.ndarray
    effort: np.ndarray  # applied (after the actuator) [N m or N]
    wrench_on_object: np.ndarray  # 6, at the grasp point


@dataclass
class Measurement:
    arms: list[ArmMeasurement]
    object_position: np.ndarray  # centre of mass [m]
    object_rotation: np.ndarray
    object_twist: np.ndarray  # 6: COM linear velocity, angular velocity (world)
    contact_wrench: np.ndarray  # 6, on the object, referred to its COM


class Plant(Protocol):
    scenario: Scenario
    time: float

    def step(self, commands: list[np.ndarray], hold: tuple[str, float] | None = None) -> None: ...

    def measure(self) -> Measurement: ...

    def hold_efforts(self, mode: str, damping: float) -> list[np.ndarray]: ...

    def close(self) -> None: ...


def make_actuator(scenario: Scenario, size: int) -> Actuator:
    """The actuator of ``size`` joints the scenario asks for, stepped at the physics rate."""
    if scenario.actuator.kind == "butterworth2":
        return ButterworthActuator(
            scenario.actuator.cutoff_rad_s, scenario.physics.physics_step_s, size
        )
    return DirectActuator(size)
