"""The rules' test rig: a cycle on a real scenario's controller (no DDS), its outputs and log
kept as lists, and a wall clock the test moves."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mic_controller import topics
from mic_controller.core.laws import ObjectState
from mic_controller.rules.node_config import SPEC, configure, scenario_defaults
from mic_controller.rules.safe_step import StepResult
from mic_controller.rules.tick_cycle import TickCycle
from mic_controller.scenario import load_scenario

MS = 1_000_000  # one tick of the 1 kHz scenarios [ns]


@dataclass
class Outputs:
    """What the cycle sent: each tick's stamp and result; the commands sent again."""

    ticks: list[tuple[int, StepResult]] = field(default_factory=list)
    again: int = 0
    listens: bool = True

    def send(self, stamp_ns: int, result: StepResult, compute_s: float) -> None:
        self.ticks.append((stamp_ns, result))

    def send_again(self) -> None:
        self.again += 1

    def listening(self) -> bool:
        return self.listens

    def waiting_for(self) -> str:
        return "no subscription matched"

    @property
    def stamps(self) -> list[int]:
        return [stamp for stamp, _ in self.ticks]


@dataclass
class Log:
    lines: list[tuple[str, str]] = field(default_factory=list)

    def info(self, message: str, **kwargs: Any) -> None:
        self.lines.append(("info", message))

    def warning(self, message: str, **kwargs: Any) -> None:
        self.lines.append(("warning", message))

    def error(self, message: str, **kwargs: Any) -> None:
        self.lines.append(("error", message))

    def count(self, text: str, level: str | None = None) -> int:
        return sum(text in m and level in (None, lv) for lv, m in self.lines)


class Clock:
    """Wall time [s] that moves only when the test says."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@dataclass
class Rig:
    """A cycle and what surrounds it; :meth:`feed` plays the simulator."""

    cycle: TickCycle
    out: Outputs
    log: Log
    clock: Clock
    q: np.ndarray
    position: np.ndarray

    def sample(self, topic: str, tick: int, value: Any = None) -> None:
        if value is None:
            if topic == topics.JOINT_STATES:
                value = (self.q.copy(), np.zeros_like(self.q))
            elif topic == topics.OBJECT_ODOM:
                value = ObjectState(self.position.copy(), np.eye(3), np.zeros(6))
            else:
                value = np.zeros(6)
        self.cycle.store(topic, tick * MS, value)

    def feed(self, tick: int, skip: tuple[str, ...] = (), joints_last: bool = True) -> None:
        """Every input's sample of ``tick`` but those in ``skip``, /joint_states last."""
        order = [t for t in self.cycle.samples.latest if t != topics.JOINT_STATES]
        order = [*order, topics.JOINT_STATES] if joints_last else [topics.JOINT_STATES, *order]
        for topic in order:
            if topic not in skip:
                self.sample(topic, tick)


def make_rig(scenario: str = "paper_1dof", **values: Any) -> Rig:
    """A cycle on ``scenario`` (paper_1dof: the exact estimator, lockstep on the sensors, a
    50 ms sensor timeout), parameters ``values`` over the scenario's."""
    s = load_scenario(scenario)
    defaults = SPEC.defaults({**scenario_defaults(s), "scenario": scenario, **values})
    config, controller, trajectory = configure(s, SPEC.check(defaults))
    out, log, clock = Outputs(), Log(), Clock()
    cycle = TickCycle(config.cycle, controller, trajectory, out, log, clock)
    q = np.concatenate([a.initial_q for a in s.arms])
    return Rig(cycle, out, log, clock, q, np.asarray(s.object.initial_position, dtype=float))
