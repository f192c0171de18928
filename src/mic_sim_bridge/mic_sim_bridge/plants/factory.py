"""The plant a scenario describes: the paper's chain if it has a ``plant:`` section, else the
PyBullet multi-arm plant."""

from __future__ import annotations

from mic_controller.scenario import Scenario
from mic_sim_bridge.plants.chain import ChainPlant
from mic_sim_bridge.plants.multibody import MultibodyPlant


def make_plant(scenario: Scenario) -> ChainPlant | MultibodyPlant:
    """The plant a scenario describes."""
    return ChainPlant(scenario) if scenario.plant is not None else MultibodyPlant(scenario)
