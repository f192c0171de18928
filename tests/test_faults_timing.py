"""Timing faults (issue #9) on a running mic_node, with the test playing the simulator: one input
topic drops out, a burst at many times the rate; and the
singular situations (a stretched arm, degenerate grasps). Each test's docstring states what
mic_node must do. Measured figures are printed (``pytest -s``) and never asserted as times."""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from harness import REPO, Proc, Processes, TopicProbe, executable_path, rss_kib
from mic_controller import factory, topics
from mic_controller.scenario import Scenario, load_scenario, read_yaml
from mic_msgs.msg import EffortCommand, MicState

pytestmark = pytest.mark.ros
MIC_NODE = executable_path("mic_controller", "mic_node")
MS = 1_000_000  # one tick of the 1 kHz scenarios [ns]
STALE = MicState.STATUS_STALE_SENSORS
# The law did not run, or ran on refused input, or produced a non-finite effort:
NOT_THE_LAW = (
    MicState.STATUS_STALE_SENSORS
    | MicState.STATUS_INPUT_REJECTED
    | MicState.STATUS_NONFINITE_OUTPUT
)


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def tick_of(msg: Any) -> int:
    return round(stamp_ns(msg) / MS)


class PlayedSim:
    """The test plays the simulator for mic_node: per tick one consistent sample on every input
    topic (joint states, each wrist wrench, the object odometry, the contact wrench), stamped
    with the tick's sensor time; any topic can be left out. The arms and the object stay at
    ``q`` and the object's initial pose, at rest; every wrench is zero."""

    def __init__(self, probe: TopicProbe, scenario: Scenario, q: np.ndarray | None = None) -> None:
        self.probe, self.scenario = probe, scenario
        self.pub = {
            topics.JOINT_STATES: probe.publisher(topics.JOINT_STATES, JointState),
            topics.OBJECT_ODOM: probe.publisher(topics.OBJECT_ODOM, Odometry),
            topics.CONTACT_WRENCH: probe.publisher(topics.CONTACT_WRENCH, WrenchStamped),
        }
        for arm in scenario.arms:
            self.pub[topics.ft_wrench(arm.name)] = probe.publisher(
                topics.ft_wrench(arm.name), WrenchStamped
            )
        self.commands: list[Any] = probe.subscribe(topics.EFFORT_COMMAND, EffortCommand)
        self.states: list[Any] = probe.subscribe(topics.MIC_STATE, MicState)
        self.names = [topics.joint_state_name(a.name, j) for a in scenario.arms for j in a.joints]
        self.q = np.concatenate([a.initial_q for a in scenario.arms]) if q is None else q
        self.position = [float(v) for v in scenario.object.initial_position]
        self.order = list(self.pub)
        self._answered = 0  # commands[:_answered] are in _answers
        self._answers: dict[int, list[Any]] = {}

    def message(self, topic: str, tick: int) -> Any:
        if topic == topics.JOINT_STATES:
            msg = JointState(
                name=self.names, position=self.q.tolist(), velocity=[0.0] * len(self.names)
            )
        elif topic == topics.OBJECT_ODOM:
            msg = Odometry()
            msg.header.frame_id, msg.child_frame_id = topics.WORLD_FRAME, topics.OBJECT_FRAME
            p = msg.pose.pose.position
            p.x, p.y, p.z = self.position
            msg.pose.pose.orientation.w = 1.0
        else:
            msg = WrenchStamped()
            msg.header.frame_id = topics.WORLD_FRAME
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(tick * MS, 1_000_000_000)
        return msg

    def send(self, tick: int, skip: Iterable[str] = (), only: Iterable[str] | None = None) -> None:
        chosen = list(only) if only is not None else self.order
        for topic in chosen:
            if topic not in skip:
                self.pub[topic].publish(self.message(topic, tick))

    def answers(self) -> dict[int, list[Any]]:
        """Commands received so far, by the tick they answer."""
        for cmd in self.commands[self._answered :]:
            self._answers.setdefault(tick_of(cmd), []).append(cmd)
        self._answered = len(self.commands)
        return self._answers

    def step(self, tick: int, expect_answer: bool, node: Proc, **kwargs: Any) -> bool:
        """Send a tick; wait for its answer (generously) when one is expected, else briefly."""
        self.send(tick, **kwargs)
        return self.probe.spin_until(
            lambda: tick in self.answers(), 20.0 if expect_answer else 0.003, [node]
        )

    def connect(self, node: Proc) -> int:
        """Send tick 0 until mic_node answers it (discovery); returns the next tick."""

        def answered() -> bool:
            self.send(0)
            return self.probe.spin_until(lambda: 0 in self.answers(), 0.2)

        assert self.probe.spin_until(answered, 60.0, [node]), node.output()
        return 1


def start_mic_node(procs: Processes, scenario: str | Path, *params: str) -> Proc:
    args: list[Any] = [MIC_NODE, "--ros-args", "-p", f"scenario:={scenario}"]
    for p in params:
        args += ["-p", p]
    return procs.start(args, name="mic_node")


def effort_limits(scenario: Scenario) -> np.ndarray:
    return np.concatenate(
        [factory.arm_model(a, scenario.physics.gravity).effort_limits for a in scenario.arms]
    )


def check_efforts(commands: Iterable[Any], limits: np.ndarray) -> float:
    """Every effort finite and within the limits; returns the largest |effort|."""
    largest = 0.0
    for cmd in commands:
        effort = np.asarray(cmd.effort)
        assert np.all(np.isfinite(effort)), cmd
        assert np.all(np.abs(effort) <= limits + 1e-9), (effort, limits)
        largest = max(largest, float(np.abs(effort).max()))
    return largest


@pytest.fixture
def dual_arm(procs: Processes, probe: TopicProbe) -> Iterator[tuple[PlayedSim, Proc]]:
    """mic_node on dual_arm_box (default timeouts: 0.05 s of sensor time, 0.5 s wall), connected."""
    scenario = load_scenario("dual_arm_box")
    sim = PlayedSim(probe, scenario)
    node = start_mic_node(procs, "dual_arm_box")
    sim.connect(node)
    yield sim, node
    assert node.returncode is None, node.output()[-3000:]
    assert "Traceback" not in node.output()


# ----------------------------------------------------------------------------- dropout


def run_dropout(
    sim: PlayedSim, node: Proc, dropped: str, first: int
) -> tuple[dict[int, Any], range, float]:
    """Ticks from ``first`` on, 200 normal, 500 without ``dropped``, 200 normal: paced like a
    lockstep simulator (each tick's answer awaited, briefly for the ticks the rule says
    mic_node waits on). Returns MicState by tick, the dropout's ticks and the wall time taken."""
    drop = range(first + 200, first + 700)
    end = first + 900
    started = time.monotonic()
    for tick in range(first, end):
        dropping = tick in drop
        waits = dropping and (tick - (drop.start - 1)) * MS <= 50 * MS
        sim.step(tick, not waits, node, skip=(dropped,) if dropping else ())
    wall = time.monotonic() - started
    assert sim.probe.spin_until(lambda: end - 1 in sim.answers(), 20.0, [node])
    sim.probe.spin_until(lambda: False, 0.2)  # anything late arrives
    return {tick_of(s): s for s in sim.states}, drop, wall


@pytest.mark.parametrize("dropped", [topics.OBJECT_ODOM, topics.ft_wrench("left")])
def test_one_input_dropping_out_for_half_a_second_means_safe_output_then_the_law_again(
    dual_arm: tuple[PlayedSim, Proc], dropped: str
) -> None:
    """One input topic pauses for 0.5 s of sensor time (500 ticks) while the others go on.

    Expected (mic_node's documented rule): a tick runs when every input holds its stamp, or
    when an input is more than sensor_timeout_s (0.05 s) behind -- so the first 50 ticks of the
    dropout go unanswered (mic_node waits for the late sample), and from then on every tick
    is answered with STATUS_STALE_SENSORS and gravity compensation (no law). One warning names
    the topic. Within one tick of the topic's return the law is back (no stale bit) and one
    "fresh again" line says so: the tick on which the topic returns may still run stale, since
    its /joint_states can arrive before the returning sample and a stale topic does not hold a
    tick up. Efforts are finite and within the effort limits throughout."""
    sim, node = dual_arm
    first = 1
    states, drop, wall = run_dropout(sim, node, dropped, first)
    end = drop.stop + 200
    answers = sim.answers()
    unanswered = [t for t in range(first, end) if t not in answers]
    assert unanswered == list(range(drop.start, drop.start + 50)), unanswered
    stale = [t for t in range(first, end) if t in states and states[t].status & STALE]
    assert stale[: len(drop) - 50] == list(range(drop.start + 50, drop.stop)), stale[:3]
    back = drop.stop if stale[-1] < drop.stop else stale[-1] + 1
    assert back <= drop.stop + 1, f"stale until tick {stale[-1]}"
    assert all(not states[t].status & STALE for t in range(back, end))
    gravity = np.concatenate(
        [
            factory.arm_model(a, sim.scenario.physics.gravity).gravity_torque(a.initial_q)
            for a in sim.scenario.arms
        ]
    )
    for t in stale:
        np.testing.assert_allclose(states[t].effort_commanded, gravity, atol=1e-9)
    assert all(not states[t].status & STALE for t in range(first, drop.start))
    largest = check_efforts(sim.commands, effort_limits(sim.scenario))
    out = node.output()
    assert out.count(f"{dropped}: stale or missing") == 1, out[-3000:]
    assert out.count(f"{dropped}: fresh again") == 1, out[-3000:]
    print(
        f"\n{dropped} dropout of 500 ticks: {len(unanswered)} ticks waited for (the first "
        f"{len(unanswered)} ms of sensor time), {len(stale)} answered stale with gravity "
        f"compensation, the law back {back - drop.stop} tick(s) after the topic's return; "
        f"max |effort| {largest:.1f} N m; {end - first} ticks in {wall:.1f} s of wall time"
    )


# ----------------------------------------------------------------------------- burst


def test_a_burst_at_ten_times_the_rate_is_absorbed_with_bounded_memory(
    dual_arm: tuple[PlayedSim, Proc],
) -> None:
    """2000 ticks are published back to back, paced at 10 kHz (ten times the scenario's rate;
    slower if the test process cannot publish that fast), without waiting for answers.

    Expected: mic_node stays up; its queues are bounded (keep-last depth 100 per topic), so
    its memory does not grow with the burst (RSS growth well under 50 MiB) and some ticks may
    be dropped; it never answers a tick older than one it answered; every effort is finite and
    within the limits; it catches up -- the burst's last tick is answered -- and afterwards
    answers a lockstep-paced tick as before."""
    sim, node = dual_arm
    limits = effort_limits(sim.scenario)
    for tick in range(1, 101):  # warm up at the lockstep pace
        assert sim.step(tick, True, node)
    rss_before = rss_kib(node.popen.pid)
    first, count = 101, 2000
    burst = [  # serialized beforehand: publishing bytes is the fastest the test can go
        [(sim.pub[t], serialize_message(sim.message(t, first + i))) for t in sim.order]
        for i in range(count)
    ]
    started = time.monotonic()
    for i, samples in enumerate(burst):
        while time.monotonic() < started + i * 1e-4:
            pass
        for pub, data in samples:
            pub.publish(data)
    published = time.monotonic() - started
    last = first + count - 1
    assert sim.probe.spin_until(lambda: last in sim.answers(), 60.0, [node]), node.output()[-3000:]
    caught_up = time.monotonic() - started
    rss_after = rss_kib(node.popen.pid)
    for tick in range(last + 1, last + 51):
        assert sim.step(tick, True, node), f"tick {tick} unanswered after the burst"
    answers = sim.answers()
    in_burst = [t for t in range(first, last + 1) if t in answers]
    stamps = [tick_of(c) for c in sim.commands]
    assert all(b >= a for a, b in itertools.pairwise(stamps)), "an answer went back"
    largest = check_efforts(sim.commands, limits)
    stale = sum(1 for s in sim.states if first <= tick_of(s) <= last and s.status & STALE)
    growth = rss_after - rss_before
    assert growth < 50 * 1024, f"mic_node's RSS grew by {growth} KiB over the burst"
    print(
        f"\nburst: {count} ticks published in {published:.2f} s ({count / published:.0f} ticks/s, "
        f"{count / published / 1000:.1f}x the 1 kHz rate); mic_node answered {len(in_burst)} "
        f"({stale} of them stale) and caught up {caught_up:.2f} s after the burst began; RSS "
        f"{rss_before / 1024:.1f} -> {rss_after / 1024:.1f} MiB; max |effort| {largest:.1f} N m"
    )


# ----------------------------------------------------------------------------- duplicates


# Duplicated, shuffled and late samples: the rules' unit tests hold them without DDS
# (tests/rules/test_rules_tick_cycle.py: re-sent ticks, samples twice in a row, ticks out of
# order, a late older sample).


# ----------------------------------------------------------------------------- singular situations


def dual_arm_variant(tmp_path: Path, name: str, change: Any) -> Path:
    """A copy of dual_arm_box.yaml, changed by ``change(data)``, written under tmp_path."""
    data = read_yaml((REPO / "config/scenarios/dual_arm_box.yaml").read_text())
    change(data)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def played_variant(
    procs: Processes, probe: TopicProbe, tmp_path: Path, name: str, change: Any
) -> tuple[Scenario, PlayedSim, Proc]:
    """mic_node on a :func:`dual_arm_variant`, connected to the test playing its simulator."""
    path = dual_arm_variant(tmp_path, name, change)
    scenario = load_scenario(path)
    sim = PlayedSim(probe, scenario)
    node = start_mic_node(procs, path)
    sim.connect(node)
    return scenario, sim, node


def stretched_and_holding(data: dict[str, Any]) -> None:
    """Both iiwa fully stretched (all joints 0: straight up, a singularity), and the box held
    where their end-effectors then are: grasps, object and a held trajectory made consistent
    with the stretched pose (from the arms' forward kinematics)."""
    from scipy.spatial.transform import Rotation  # noqa: PLC0415

    scenario = load_scenario("dual_arm_box")
    tips = []
    for arm in scenario.arms:
        terms = factory.arm_model(arm, scenario.physics.gravity).compute(np.zeros(7), np.zeros(7))
        tips.append((terms.position.copy(), terms.rotation.copy()))
    centre = (tips[0][0] + tips[1][0]) / 2
    for arm in data["arms"]:
        arm["initial_q"] = [0.0] * 7
    data["object"]["initial_position"] = centre.tolist()
    for grasp, (position, rotation) in zip(data["grasps"], tips, strict=True):
        grasp["position"] = (position - centre).tolist()
        grasp["rpy"] = Rotation.from_matrix(rotation).as_euler("xyz").tolist()
    data["trajectory"] = {"type": "hold", "start_position": centre.tolist()}


def run_ticks(sim: PlayedSim, node: Proc, ticks: range, q: np.ndarray | None = None) -> list[Any]:
    """Lockstep-paced ticks (each answer awaited); returns their MicStates."""
    if q is not None:
        sim.q = q
    for tick in ticks:
        assert sim.step(tick, True, node), f"tick {tick} unanswered\n{node.output()[-3000:]}"
    sim.probe.spin_until(lambda: {tick_of(s) for s in sim.states} >= set(ticks), 20.0, [node])
    return [s for s in sim.states if tick_of(s) in ticks]


def test_arms_at_their_stretched_singularity_get_damped_bounded_efforts(
    procs: Processes, probe: TopicProbe, tmp_path: Path
) -> None:
    """Both iiwa fully stretched (all joints 0), holding a box placed where their end-effectors
    are: J H^-1 J^T is singular. Then a joint 1 mrad off the singularity.

    Expected: every tick reports STATUS_JACOBIAN_DAMPED with MicState.jacobian_damping > 0 for
    both arms, the law runs (no stale or rejected input, no non-finite output), and the damped
    inverse keeps the efforts bounded: finite, and -- at rest on the grasp, nothing to
    accelerate -- not even needing the effort limits (no clipping)."""
    scenario, sim, node = played_variant(procs, probe, tmp_path, "stretched", stretched_and_holding)
    at = run_ticks(sim, node, range(1, 201))
    near_q = np.zeros(14)
    near_q[[1, 8]] = 1e-3
    near = run_ticks(sim, node, range(201, 401), near_q)
    limits = effort_limits(scenario)
    unsaturated = 0.0
    for s in at + near:
        assert s.status & MicState.STATUS_JACOBIAN_DAMPED, s.status
        assert not s.status & NOT_THE_LAW, s.status
        assert np.all(np.asarray(s.jacobian_damping) > 0.0), s.jacobian_damping
        assert np.all(np.isfinite(s.effort_unsaturated))
        assert not any(s.effort_saturated)
        unsaturated = max(unsaturated, float(np.abs(s.effort_unsaturated).max()))
    largest = check_efforts(sim.commands, limits)
    assert node.returncode is None and "Traceback" not in node.output()
    print(
        f"\nstretched singularity: damping {list(at[-1].jacobian_damping)} at q = 0, "
        f"{list(near[-1].jacobian_damping)} 1 mrad off; max |effort| {largest:.2f} N m "
        f"(limits {limits.max():g}), no clipping needed"
    )


def test_arms_stretched_away_from_their_grasps_are_damped_and_bounded(
    dual_arm: tuple[PlayedSim, Proc],
) -> None:
    """dual_arm_box's arms reported fully stretched (all joints 0) while the box is where it was:
    the end-effectors are 0.7 m from their grasps, at the singularity.

    Expected: STATUS_JACOBIAN_DAMPED (jacobian_damping > 0 for both arms) on every tick, the
    efforts finite and never beyond the limits (clipped where the law asks for more)."""
    sim, node = dual_arm
    states = run_ticks(sim, node, range(1, 201), np.zeros(14))
    for s in states:
        assert s.status & MicState.STATUS_JACOBIAN_DAMPED, s.status
        assert np.all(np.asarray(s.jacobian_damping) > 0.0)
        assert np.all(np.isfinite(s.effort_unsaturated))
    saturated = sum(1 for s in states if s.status & MicState.STATUS_EFFORT_SATURATED)
    largest = check_efforts(sim.commands, effort_limits(sim.scenario))
    unsaturated = max(float(np.abs(s.effort_unsaturated).max()) for s in states)
    print(
        f"\nstretched away from the grasps: max |effort| {largest:.1f} N m (the law asked for up "
        f"to {unsaturated:.1f} N m; {saturated} ticks clipped); damping "
        f"{list(states[-1].jacobian_damping)}"
    )


def coincident_grasps(data: dict[str, Any]) -> None:
    """Both grasp points at the box's centre of mass, no squeeze."""
    for grasp in data["grasps"]:
        grasp["position"] = [0.0, 0.0, 0.0]
    del data["controller"]["squeeze_pairs"], data["controller"]["squeeze_forces"]


def far_collinear_grasps(data: dict[str, Any]) -> None:
    """Both grasp points on the x axis through the centre of mass, 300 and 300.3 m from it."""
    data["grasps"][0]["position"] = [300.0, 0.0, 0.0]
    data["grasps"][1]["position"] = [300.3, 0.0, 0.0]


def test_grasps_on_one_point_need_no_regularization_with_six_dof_grasps(
    procs: Processes, probe: TopicProbe, tmp_path: Path
) -> None:
    """Both grasp points at the box's centre of mass (all on one line -- on one point).

    The scenario's grasps transmit full wrenches (G(i) = [[1, 0], [[r]x, 1]], W = 1: mic_node
    sets no weight), so G W^-1 G^T = sum G(i) G(i)^T stays well conditioned for grasp points on
    one line or at one point: the grasp moments resist the moment about the line. Expected: no
    STATUS_GRASP_REGULARIZED, a small grasp_condition_number, the law running, efforts finite
    and within the limits (the arms' end-effectors are 0.15 m from these grasps: clipped)."""
    scenario, sim, node = played_variant(procs, probe, tmp_path, "coincident", coincident_grasps)
    states = run_ticks(sim, node, range(1, 201))
    for s in states:
        assert not s.status & (MicState.STATUS_GRASP_REGULARIZED | NOT_THE_LAW), s.status
        assert s.grasp_regularization == 0.0
        assert s.grasp_condition_number < 10.0
    largest = check_efforts(sim.commands, effort_limits(scenario))
    print(
        f"\ngrasps at one point: condition number {states[-1].grasp_condition_number:.3g}, "
        f"no regularization; max |effort| {largest:.1f} N m"
    )


def test_an_ill_conditioned_grasp_is_regularized_and_the_efforts_stay_bounded(
    procs: Processes, probe: TopicProbe, tmp_path: Path
) -> None:
    """Both grasp points on one line 300 m from the centre of mass (0.3 m apart): for these
    6-DOF grasps that is what makes G W^-1 G^T singular to rounding (condition ~8e9 > 1e8).

    Expected: every tick reports STATUS_GRASP_REGULARIZED with grasp_regularization > 0 and
    grasp_condition_number > 1e8; the law runs (no stale, rejected or non-finite flags); the
    efforts stay finite and within the limits (clipped: the grasps are far from the hands)."""
    scenario, sim, node = played_variant(
        procs, probe, tmp_path, "far_collinear", far_collinear_grasps
    )
    states = run_ticks(sim, node, range(1, 201))
    for s in states:
        assert s.status & MicState.STATUS_GRASP_REGULARIZED, s.status
        assert not s.status & NOT_THE_LAW, s.status
        assert s.grasp_regularization > 0.0 and s.grasp_condition_number > 1e8
        assert np.all(np.isfinite(s.effort_unsaturated))
    largest = check_efforts(sim.commands, effort_limits(scenario))
    print(
        f"\ngrasps 300 m out on one line: condition number {states[-1].grasp_condition_number:.3g}, "
        f"regularization {states[-1].grasp_regularization:.3g}; max |effort| {largest:.1f} N m"
    )


def test_coincident_grasp_points_with_a_squeeze_pair_are_refused_at_start(
    procs: Processes, tmp_path: Path
) -> None:
    """Both grasp points at one place while the controller squeezes between them (dual_arm_box's
    squeeze pair): no squeeze direction exists. Expected, as for any bad scenario: mic_node
    stops at start with one line naming the problem and status 2."""

    def change(data: dict[str, Any]) -> None:
        for grasp in data["grasps"]:
            grasp["position"] = [0.0, 0.0, 0.0]

    node = start_mic_node(procs, dual_arm_variant(tmp_path, "coincident_squeeze", change))
    node.wait_for_output("ticks from sensors", 30.0)  # started, or exited
    assert node.returncode == 2, f"mic_node started:\n{node.output()}"
    assert "coincide" in node.stderr() and len(node.stderr().strip().splitlines()) == 1
