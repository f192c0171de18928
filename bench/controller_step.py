"""Controller tick against the bare Pinocchio calls it needs, measured in the same run.

Scenario: two 7-DOF KUKA iiwa (pybullet_data) facing each other, bases at x = -0.8 m and
x = +0.8 m (the right one turned by pi about z), carry a 2 kg box (0.3 x 0.2 x 0.2 m)
grasped at its -x and +x faces. One :class:`CooperativeController` per law (mic, oic),
contact estimator fd1, 1 kHz ticks with slowly varying measured states.

Figures (per call, median and p99):
- ``step()`` of the MIC and of the OIC controller (the compiled tick, core.tick_kernel);
- ``step()`` of the MIC controller with ``compiled=False`` (the numpy reference it replaces);
- ``ArmModel.compute`` for both arms (the reference's arm terms: the tick's plus H by crba).
Floor, in the same loop on the same states: the Pinocchio calls a tick makes for both arms
(ArmModel.pinocchio_terms: forwardKinematics with v and a = 0, updateFramePlacement,
getFrameClassicalAcceleration, computeJointJacobians from those placements, getFrameJacobian,
nonLinearEffects, computeMinverse). For comparison with runs before 2026-12-17 14:40 UTC, also
MIC ``step()`` against the floor they measured: the same calls plus crba (H, which the tick
never read) and computeJointJacobians with q (its own forward kinematics), ~25 % more.
Then MIC ``step()`` and the floor once more on the first 1000 states, each call after a 1 ms
sleep, as between the loop's ticks (an idle core of this VM loses its caches).

Usage: ``python bench/controller_step.py [--ticks N] [--runs N] [--json out.json] [--profile mic]``
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import math
import os
import pstats
import random
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pybullet_data
from _bench_common import Row, Timing, print_runs_summary, print_table, write_json

from mic_controller.core.arm_model import ArmModel
from mic_controller.core.estimator import ContactEstimator
from mic_controller.core.impedance import ImpedanceGains
from mic_controller.core.laws import (
    ArmState,
    ControllerInput,
    CooperativeController,
    Grasp,
    Law,
    ObjectState,
)
from mic_controller.core.object_dynamics import STANDARD_GRAVITY, RigidObject
from mic_controller.core.spatial import pose_error
from mic_controller.core.trajectory import MinimumJerk

IIWA_URDF = os.path.join(pybullet_data.getDataPath(), "kuka_iiwa/model.urdf")
EE_FRAME = "lbr_iiwa_link_7"
DT = 1e-3  # [s], 1 kHz
TARGET_RATIO = 3.0
IDLE_S = 1e-3  # [s], the sleep before each call of the "after 1 ms asleep" figures
ASLEEP_TICKS = 1000

BOX_MASS = 2.0  # [kg]
BOX_SIZE = np.array([0.3, 0.2, 0.2])  # [m]
BOX_START = np.array([0.0, 0.0, 0.55])  # [m], centre of mass
BOX_LIFT = np.array([0.0, 0.0, 0.1])  # [m], the trajectory's displacement


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def box_object() -> RigidObject:
    a, b, c = BOX_SIZE
    inertia = BOX_MASS / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    return RigidObject.create(BOX_MASS, inertia)


def grasps() -> list[Grasp]:
    """Left arm at the -x face, right arm at the +x face; the flange z axis into the box, the
    flange x axis down for both (so the right arm's posture mirrors the left one's)."""
    half = 0.5 * BOX_SIZE[0]
    return [
        Grasp.create([-half, 0.0, 0.0], _rot_y(0.5 * math.pi)),
        Grasp.create([half, 0.0, 0.0], _rot_z(math.pi) @ _rot_y(0.5 * math.pi)),
    ]


def inverse_kinematics(
    arm: ArmModel, position: np.ndarray, rotation: np.ndarray, q0: np.ndarray
) -> np.ndarray:
    """Joint positions putting the end-effector at (position, rotation): damped least squares
    from ``q0``, checked against the joint limits."""
    q = q0.copy()
    for _ in range(500):
        terms = arm.compute(q, np.zeros(arm.nv))
        error = pose_error(position, rotation, terms.position, terms.rotation)
        if np.linalg.norm(error) < 1e-11:
            break
        J = terms.jacobian
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(6), error)
    else:
        raise RuntimeError(f"IK did not converge for {arm.ee_frame}: error {error}")
    if np.any(q < arm.position_lower) or np.any(q > arm.position_upper):
        raise RuntimeError(f"IK left the joint limits: {q}")
    return q


def make_arms() -> list[ArmModel]:
    bases = [(np.array([-0.8, 0.0, 0.0]), np.eye(3)), (np.array([0.8, 0.0, 0.0]), _rot_z(math.pi))]
    arms = [
        ArmModel(
            IIWA_URDF,
            EE_FRAME,
            base_position=p,
            base_rotation=R,
            posture_stiffness=20.0,
            posture_damping=4.0,
        )
        for p, R in bases
    ]
    for arm, grasp in zip(arms, grasps(), strict=True):
        arm.rest_q = inverse_kinematics(
            arm,
            BOX_START + grasp.r_com_to_grasp_body,
            grasp.rotation_object_to_grasp,
            np.array([0.0, 0.8, 0.0, -1.2, 0.0, 0.9, 0.0]),
        )
    return arms


def make_controller(arms: list[ArmModel], law: Law, compiled: bool = True) -> CooperativeController:
    obj = box_object()
    object_gains = ImpedanceGains.from_values(
        [2.0, 2.0, 2.0, 0.05, 0.05, 0.05], [60.0] * 3 + [1.5] * 3, [400.0] * 3 + [10.0] * 3
    )
    ee_gains = ImpedanceGains.from_values(
        [2.0, 2.0, 2.0, 0.05, 0.05, 0.05], [80.0] * 3 + [2.0] * 3, [800.0] * 3 + [20.0] * 3
    )
    return CooperativeController(
        arms,
        obj,
        grasps(),
        object_gains,
        ee_gains,
        ContactEstimator(obj, "fd1"),
        law,
        compiled=compiled,
    )


def make_inputs(arms: list[ArmModel], ticks: int) -> list[ControllerInput]:
    """Slowly varying, consistent measurements: the box lifts 10 cm (minimum jerk) with a
    small wobble about the desired motion, the joints follow it (inverse kinematics of the
    grasp points, warm-started tick to tick; q' by differences), the sensors carry the weight."""
    trajectory = MinimumJerk(BOX_START, BOX_START + BOX_LIFT, duration=max(ticks * DT, 1.0))
    weight_share = -0.5 * BOX_MASS * STANDARD_GRAVITY  # each arm pushes up half the weight
    q_last = [arm.rest_q.copy() for arm in arms]
    inputs = []
    for k in range(ticks):
        t = k * DT
        desired = trajectory.sample(t)
        wobble = 0.002 * math.sin(2.0 * math.pi * 0.7 * t)
        wobble_rate = 0.002 * 2.0 * math.pi * 0.7 * math.cos(2.0 * math.pi * 0.7 * t)
        position = desired.position + np.array([wobble, -0.5 * wobble, 0.3 * wobble])
        rotation = _rot_z(0.5 * wobble) @ desired.rotation
        twist = desired.twist + wobble_rate * np.array([1.0, -0.5, 0.3, 0.0, 0.0, 0.5])
        states = []
        for i, (arm, grasp) in enumerate(zip(arms, grasps(), strict=True)):
            q = inverse_kinematics(
                arm,
                position + rotation @ grasp.r_com_to_grasp_body,
                rotation @ grasp.rotation_object_to_grasp,
                q_last[i],
            )
            qdot = (q - q_last[i]) / DT
            q_last[i] = q
            wrench = np.zeros(6)
            wrench[:3] = weight_share + 0.2 * math.sin(2.0 * math.pi * 3.0 * t + i)
            states.append(ArmState(q, qdot, wrench))
        inputs.append(
            ControllerInput(t, ObjectState(position, rotation, twist), states, desired, None)
        )
    return inputs


@dataclass
class _FloorArm:
    model: pin.Model
    data: pin.Data
    frame_id: int


def make_floor(arms: list[ArmModel], before: bool = False) -> Callable[[ControllerInput], None]:
    """The bare Pinocchio calls of one tick for every arm (own Data: the arms' stay untouched);
    ``before``: the floor of the runs before 2026-12-17 14:40 UTC (see the module docstring)."""
    floor_arms = [
        _FloorArm(arm.model, arm.model.createData(), arm.model.getFrameId(arm.ee_frame))
        for arm in arms
    ]
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    zero = np.zeros(arms[0].nv)

    def floor(inp: ControllerInput) -> None:
        for fa, state in zip(floor_arms, inp.arms, strict=True):
            model, data, fid, q, v = fa.model, fa.data, fa.frame_id, state.q, state.qdot
            pin.forwardKinematics(model, data, q, v, zero)
            pin.updateFramePlacement(model, data, fid)
            pin.getFrameClassicalAcceleration(model, data, fid, world)
            pin.computeJointJacobians(model, data)
            pin.getFrameJacobian(model, data, fid, world)
            pin.nonLinearEffects(model, data, q, v)
            pin.computeMinverse(model, data, q)

    def floor_before(inp: ControllerInput) -> None:
        for fa, state in zip(floor_arms, inp.arms, strict=True):
            model, data, fid, q, v = fa.model, fa.data, fa.frame_id, state.q, state.qdot
            pin.forwardKinematics(model, data, q, v, zero)
            pin.updateFramePlacement(model, data, fid)
            pin.getFrameClassicalAcceleration(model, data, fid, world)
            pin.computeJointJacobians(model, data, q)
            pin.getFrameJacobian(model, data, fid, world)
            pin.crba(model, data, q)
            pin.computeMinverse(model, data, q)
            pin.nonLinearEffects(model, data, q, v)

    return floor_before if before else floor


def run(ticks: int, warmup: int, runs: int = 1) -> list[list[Row]]:
    """``runs`` measurements on the same inputs, each with fresh controllers."""
    arms = make_arms()
    inputs = make_inputs(arms, warmup + ticks)
    return [measure(arms, inputs, warmup) for _ in range(runs)]


def measure(arms: list[ArmModel], inputs: list[ControllerInput], warmup: int) -> list[Row]:
    controllers = {law: make_controller(arms, law) for law in (Law.MIC, Law.OIC)}
    reference = make_controller(arms, Law.MIC, compiled=False)
    floor = make_floor(arms)
    floor_before = make_floor(arms, before=True)

    def compute_both(inp: ControllerInput) -> None:
        for arm, state in zip(arms, inp.arms, strict=True):
            arm.compute(state.q, state.qdot)

    measured: dict[str, Callable[[ControllerInput], object]] = {
        "floor": floor,
        "floor_before": floor_before,
        "mic": controllers[Law.MIC].step,
        "oic": controllers[Law.OIC].step,
        "reference": reference.step,
        "compute": compute_both,
    }
    durations: dict[str, list[int]] = {name: [] for name in measured}
    clock = time.perf_counter_ns
    gc.collect()
    calls = list(measured.items())
    shuffle = random.Random(0).shuffle
    for k, inp in enumerate(inputs):
        # Interleaved, in an order drawn anew for each state: every figure sees the same load,
        # and none always follows the same call (the one after the numpy reference, or after
        # another's Pinocchio calls, runs with other caches: ~5 us of ~20 for the floor).
        shuffle(calls)
        for name, call in calls:
            start = clock()
            call(inp)
            elapsed = clock() - start
            if k >= warmup:
                durations[name].append(elapsed)
    floor_timing = Timing.from_ns("pinocchio calls, 2 arms", durations["floor"])
    before_timing = Timing.from_ns("former floor (+ crba), 2 arms", durations["floor_before"])
    # As in the loop, where the controller sleeps ~1 ms between ticks: on this VM an idle core
    # loses what its caches held, and the next call runs slower. Floor and step alike.
    asleep: dict[str, list[int]] = {"floor": [], "mic": []}
    for inp in inputs[warmup : warmup + ASLEEP_TICKS]:
        for name, samples in asleep.items():
            time.sleep(IDLE_S)
            start = clock()
            measured[name](inp)
            samples.append(clock() - start)
    asleep_floor = Timing.from_ns("pinocchio calls, after 1 ms asleep", asleep["floor"])
    return [
        Row(Timing.from_ns("MIC step() (2 arms)", durations["mic"]), floor_timing, TARGET_RATIO),
        Row(Timing.from_ns("OIC step() (2 arms)", durations["oic"]), floor_timing, TARGET_RATIO),
        Row(
            Timing.from_ns("MIC step(), numpy reference (compiled=False)", durations["reference"]),
            floor_timing,
        ),
        Row(Timing.from_ns("ArmModel.compute x 2 arms", durations["compute"]), floor_timing),
        Row(
            Timing.from_ns("MIC step(), against the former floor", durations["mic"]), before_timing
        ),
        Row(
            Timing.from_ns("MIC step(), after 1 ms asleep", asleep["mic"]),
            asleep_floor,
            TARGET_RATIO,
        ),
    ]


def profile(law: Law, ticks: int) -> None:
    """cProfile of ``ticks`` steps of one law, top entries by own time."""
    arms = make_arms()
    controller = make_controller(arms, law)
    inputs = make_inputs(arms, ticks)
    profiler = cProfile.Profile()
    profiler.enable()
    for inp in inputs:
        controller.step(inp)
    profiler.disable()
    stats = pstats.Stats(profiler).strip_dirs().sort_stats("tottime")
    stats.print_stats(25)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=3000, help="measured ticks (default 3000)")
    parser.add_argument("--warmup", type=int, default=200, help="unmeasured first ticks")
    parser.add_argument(
        "--runs",
        type=int,
        default=1,
        help="repeat the measurement (default 1); with more, "
        "a summary of the runs' medians and ratios follows the tables",
    )
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    parser.add_argument(
        "--profile", choices=[m.value for m in Law], help="print a cProfile of one law instead"
    )
    args = parser.parse_args()
    if args.profile:
        profile(Law(args.profile), args.ticks)
        return
    results = run(args.ticks, args.warmup, max(args.runs, 1))
    for k, rows in enumerate(results):
        run_label = f", run {k + 1} of {len(results)}" if len(results) > 1 else ""
        print_table(f"controller tick, 2 x 7-DOF iiwa, {args.ticks} ticks{run_label}", rows)
    if len(results) > 1:
        print_runs_summary(results)
    if args.json:
        write_json(
            args.json,
            "controller_step",
            results[-1],
            ticks=args.ticks,
            warmup=args.warmup,
            runs=[[row.ratio for row in rows] for rows in results],
        )


if __name__ == "__main__":
    main()
