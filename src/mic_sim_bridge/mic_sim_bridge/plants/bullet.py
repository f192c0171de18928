"""PyBullet, imported quietly, and the set-up of a world every plant starts from.

PyBullet traps handled in the plants (see the project's notes): inertias from the URDF,
damping zeroed, default motors disabled, torque re-sent every step, gravity and step set
explicitly, Python lists (not numpy arrays) to the dynamics calls.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any

from mic_controller.scenario import Scenario


def _import_pybullet_quietly() -> Any:
    """``import pybullet``, without the "pybullet build time: ..." line its C module prints on
    stderr: a node's error output then holds only what the node says."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), 2)
            return importlib.import_module("pybullet")
    finally:
        os.dup2(saved, 2)
        os.close(saved)


pb = _import_pybullet_quietly()


def connect(scenario: Scenario) -> int:
    """A new DIRECT-mode world with the scenario's gravity [m/s^2], physics step [s] and
    solver iterations, its broad phase deterministic; the client id."""
    client = pb.connect(pb.DIRECT)
    pb.resetSimulation(physicsClientId=client)
    pb.setGravity(*scenario.physics.gravity.tolist(), physicsClientId=client)
    pb.setTimeStep(scenario.physics.physics_step_s, physicsClientId=client)
    pb.setPhysicsEngineParameter(
        numSolverIterations=scenario.physics.solver_iterations,
        deterministicOverlappingPairs=1,
        physicsClientId=client,
    )
    return client


def free_joints(body: int, client: int) -> None:
    """No hidden damping, no default velocity motors (traps 3 and 4)."""
    for link in range(-1, pb.getNumJoints(body, physicsClientId=client)):
        pb.changeDynamics(
            body,
            link,
            linearDamping=0.0,
            angularDamping=0.0,
            jointDamping=0.0,
            physicsClientId=client,
        )
    joints = list(range(pb.getNumJoints(body, physicsClientId=client)))
    if joints:
        pb.setJointMotorControlArray(
            body, joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(joints), physicsClientId=client
        )
