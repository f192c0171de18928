"""A scenario closed in one process, without ROS: the same plant and the same controller code
as sim_node + mic_node, stepped in a plain loop. The controller sees what sim_node publishes:
each tick's true measurement with the world scenario's ``sensors:`` noise added
(:class:`~mic_sim_bridge.sensors.SensorNoise`, seeded, drawn once per tick in tick order, as
sim_node draws it); without noise keys the measurement is passed on untouched.

It is the floor the closed-loop benchmarks compare the three-process DDS loop with, and a
quick way to try a scenario variant:

    python -m mic_sim_bridge.inprocess dual_arm_box --law oic --duration 6
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from mic_controller import factory
from mic_controller.core.laws import ArmState, ControllerInput, ObjectState
from mic_controller.scenario import Scenario, load_views
from mic_sim_bridge.plants import make_plant
from mic_sim_bridge.sensors import SensorNoise


@dataclass
class InProcessRun:
    """Per tick: time [s], the true object position [m] and contact wrench [N, N m] (the
    simulator's, without noise), the object and end-effector errors, the controller's contact
    estimate F_c_hat [N, N m] and whether an effort saturated."""

    t: list[float] = field(default_factory=list)
    object_position: list[np.ndarray] = field(default_factory=list)
    contact: list[np.ndarray] = field(default_factory=list)
    object_error: list[np.ndarray] = field(default_factory=list)
    ee_error: list[np.ndarray] = field(default_factory=list)
    contact_estimate: list[np.ndarray] = field(default_factory=list)
    saturated: list[bool] = field(default_factory=list)
    wall_s: float = 0.0
    controller_s: float = 0.0
    plant_s: float = 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            k: np.asarray(getattr(self, k))
            for k in (
                "t",
                "object_position",
                "contact",
                "object_error",
                "ee_error",
                "contact_estimate",
                "saturated",
            )
        }


def run(
    scenario: Scenario,
    law: str | None = None,
    duration: float | None = None,
    estimator: str | None = None,
    world: Scenario | None = None,
) -> InProcessRun:
    """Close the loop for ``duration`` [s] of sim time (default: the scenario's): the
    controller of ``scenario`` on the plant of ``world`` (default: the same scenario), with
    the sensor noise of ``world``'s ``sensors:`` on every measurement the controller sees."""
    plant = make_plant(world or scenario)
    noise = SensorNoise((world or scenario).sensors)
    controller = factory.controller(scenario, law, estimator)
    trajectory = factory.trajectory(scenario.trajectory)
    dt = scenario.physics.control_period_s
    ticks = round((duration or scenario.duration_s) / dt)
    out = InProcessRun()
    start = time.perf_counter()
    for k in range(ticks):
        t = k * dt
        true = plant.measure()
        m = noise.apply(true)  # the very object when there is no noise
        c0 = time.perf_counter()
        inp = ControllerInput(
            t,
            ObjectState(m.object_position, m.object_rotation, m.object_twist),
            [ArmState(a.q, a.qdot, a.wrench_on_object) for a in m.arms],
            trajectory.sample(t),
            m.contact_wrench,
        )
        result = controller.step(inp)
        c1 = time.perf_counter()
        plant.step(result.efforts)
        out.plant_s += time.perf_counter() - c1
        out.controller_s += c1 - c0
        out.t.append(t)
        out.object_position.append(true.object_position)
        out.contact.append(true.contact_wrench)
        out.object_error.append(result.diagnostics.object_error)
        out.ee_error.append(result.diagnostics.ee_error)
        out.contact_estimate.append(result.diagnostics.contact_wrench_estimated)
        out.saturated.append(result.any_saturated)
    out.wall_s = time.perf_counter() - start
    plant.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="inprocess", description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario")
    parser.add_argument("--law", default=None)
    parser.add_argument("--estimator", default=None)
    parser.add_argument("--duration", type=float, default=None)
    args = parser.parse_args(argv)
    views = load_views(args.scenario)
    scenario = views.controller
    result = run(scenario, args.law, args.duration, args.estimator, views.world)
    a = result.arrays()
    sim_s = len(a["t"]) * scenario.physics.control_period_s
    force = np.linalg.norm(a["contact"][:, :3], axis=1)
    tail = a["t"] > 0.7 * a["t"][-1]
    print(
        f"{scenario.name} {args.law or scenario.controller.law}: {sim_s:g} s sim in {result.wall_s:.2f} s "
        f"({sim_s / result.wall_s:.2f}x real time; controller {result.controller_s:.2f} s, plant {result.plant_s:.2f} s)\n"
        f"  final object error {np.linalg.norm(a['object_error'][-1][:3]):.4f} m, contact |f| final {force[-1]:.2f} N, "
        f"peak-to-peak in the last 30 % {np.ptp(force[tail]):.2f} N"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
