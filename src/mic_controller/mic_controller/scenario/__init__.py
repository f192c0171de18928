"""Scenario files: one YAML file is the source of truth of a run (world, plant, controller).

Both ``sim_node`` (the world it simulates) and ``mic_node`` (the models and gains it
controls with) read the same file, so the two can never disagree about arm models, grasp
offsets or the object. Everything is validated on load: a bad file raises
:class:`ScenarioError` with one line naming the file, the key and the problem, e.g.
``paper_1dof.yaml: arms[0].initial_q: expected 1 numbers, got 2``.

URDF references may be ``package://<pkg>/<path>`` (ament index), ``pybullet_data://<path>``
(the URDFs PyBullet ships) or a path relative to the scenario file. No ROS is imported here
unless a ``package://`` reference has to be resolved.

The format is documented key by key in ``config/scenarios/README.md``. The modules:

- :mod:`~mic_controller.scenario.schema`: the dataclasses a scenario is made of, and the
  names a file may choose from (laws, estimators, task axes);
- :mod:`~mic_controller.scenario.parse`: those dataclasses built from parsed YAML, every
  section's keys, defaults and checks;
- :mod:`~mic_controller.scenario.keys`: reading one mapping's keys with their checks, and
  :class:`ScenarioError`;
- :mod:`~mic_controller.scenario.files`: finding a scenario by name, resolving URDF references;
- :mod:`~mic_controller.scenario.loader`: reading a file (YAML 1.2 floats) into a
  :class:`Scenario`.
"""

from mic_controller.scenario.files import find_scenario, resolve_resource, scenario_search_path
from mic_controller.scenario.keys import ScenarioError
from mic_controller.scenario.loader import load_scenario, read_yaml
from mic_controller.scenario.parse import parse_scenario, rotation_from_rpy
from mic_controller.scenario.schema import (
    AXIS_NAMES,
    ESTIMATORS,
    LAWS,
    ActuatorSpec,
    ArmSpec,
    ChainPlantSpec,
    ControllerSpec,
    GainsSpec,
    GraspSpec,
    ObjectSpec,
    ObstacleSpec,
    PhysicsSpec,
    Scenario,
    SensorSpec,
    TrajectorySpec,
    WatchdogSpec,
)

__all__ = [
    "AXIS_NAMES",
    "ESTIMATORS",
    "LAWS",
    "ActuatorSpec",
    "ArmSpec",
    "ChainPlantSpec",
    "ControllerSpec",
    "GainsSpec",
    "GraspSpec",
    "ObjectSpec",
    "ObstacleSpec",
    "PhysicsSpec",
    "Scenario",
    "ScenarioError",
    "SensorSpec",
    "TrajectorySpec",
    "WatchdogSpec",
    "find_scenario",
    "load_scenario",
    "parse_scenario",
    "read_yaml",
    "resolve_resource",
    "rotation_from_rpy",
    "scenario_search_path",
]
