"""mic_node's whole tick in one process, against the law alone on the same inputs.

dual_arm_box closed in this process: the dual-arm plant steps with the efforts mic_node
computes, sim_node's own writer (``SensorImages``) turns each measurement into the
/sim/sensors bytes the bridge would publish, and they are handed to mic_node's subscription
callback, as its executor would hand them. No DDS: what is measured is the node's Python.

Figure: the callback, i.e. everything mic_node does for a tick -- the intake of /sim/sensors,
the desired motion, the law, /mic/effort_command and /mic/state written and published (no
subscriber) -- back to back, and after 1 ms asleep (as between the loop's ticks).
Floor: ``CooperativeController.step`` of a controller of its own built the same way, on the
very inputs the node's tick built, in the same loop. The ratio is what the node adds around
the law; ``bench/controller_step.py`` measures the law against Pinocchio.

Usage: ``python bench/node_tick.py [--ticks N] [--json out.json]``
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import numpy as np
import rclpy
from _bench_common import Row, Timing, print_table, write_json
from rclpy.context import Context
from rclpy.parameter import Parameter

from mic_controller import factory, topics
from mic_controller.mic_node import MicNode
from mic_sim_bridge.plants import make_plant
from mic_sim_bridge.sim_node import SensorImages

SCENARIO = "dual_arm_box"
IDLE_S = 1e-3  # [s], the sleep before each call of the "after 1 ms asleep" figures


class _Node(MicNode):
    """mic_node, keeping each tick's controller input and efforts for the bench."""

    def __init__(self, context: Context) -> None:
        super().__init__(
            context=context,
            parameter_overrides=[
                Parameter("scenario", value=SCENARIO),
                Parameter("sensor_input", value="sim_sensors"),
                Parameter("publish_per_arm", value=False),
            ],
        )
        self.last_input: Any = None
        self.last_efforts: list[np.ndarray] = []
        inputs = self.cycle._inputs

        def kept(*args: Any) -> Any:
            self.last_input = inputs(*args)
            return self.last_input

        self.cycle._inputs = kept  # type: ignore[method-assign]

    def send(self, stamp: int, result: Any, compute_s: float) -> None:
        self.last_efforts = result.efforts
        super().send(stamp, result, compute_s)


def measure(ticks: int, asleep: bool) -> tuple[list[int], list[int]]:
    """(node tick, law alone) durations [ns] over ``ticks`` closed-loop ticks."""
    # The node publishes its commands every tick: let nothing on this machine discover it.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
    context = Context()
    rclpy.init(context=context)
    node = _Node(context)
    try:
        scenario = node.config.scenario
        law = factory.controller(
            scenario, node.config.law, node.config.estimator
        )  # the scenario's gains, as the node's
        plant = make_plant(scenario)
        images = SensorImages(node.all_joints, node.arm_names)
        (subscription,) = [s for s in node.subscriptions if s.topic_name == topics.SIM_SENSORS]
        callback = subscription.callback
        period_ns = round(1e9 / scenario.physics.control_rate_hz)
        efforts = [np.zeros(len(a.joints)) for a in scenario.arms]
        node_ns, law_ns = [], []
        for k in range(1, ticks + 1):
            data = images.fill(k * period_ns, plant.measure())
            if asleep:
                time.sleep(IDLE_S)
            start = time.perf_counter_ns()
            callback(data)
            node_ns.append(time.perf_counter_ns() - start)
            if node.last_input is not None and node.last_input.t == k * period_ns * 1e-9:
                if asleep:
                    time.sleep(IDLE_S)
                start = time.perf_counter_ns()
                law.step(node.last_input)
                law_ns.append(time.perf_counter_ns() - start)
                efforts = node.last_efforts
            plant.step(efforts)
        return node_ns[100:], law_ns[100:]  # past the first ticks (compiling, first layouts)
    finally:
        node.destroy_node()
        context.try_shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    rows = []
    for asleep, suffix in ((False, ""), (True, ", after 1 ms asleep")):
        node_ns, law_ns = measure(args.ticks if not asleep else args.ticks // 2, asleep)
        rows.append(
            Row(
                Timing.from_ns(f"mic_node tick (2 arms){suffix}", node_ns),
                Timing.from_ns(f"law alone, same inputs{suffix}", law_ns),
            )
        )
    print_table(f"mic_node's tick in one process ({SCENARIO}, /sim/sensors bytes in)", rows)
    if args.json:
        write_json(args.json, "node_tick", rows, ticks=args.ticks)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
