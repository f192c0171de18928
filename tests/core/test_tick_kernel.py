"""The compiled tick (core.tick_kernel) against the numpy reference of CooperativeController.

Two controllers of the same configuration, one with ``compiled=False``, step the same
sequence of measurements; every output and every diagnostic must agree to rounding, and the
compiled one must have taken the kernel (not fallen back) wherever the kernel applies. Where
it does not (bad input, a singular arm, a half-turn error, a filtered estimator, ...), the
compiled controller must behave exactly like the reference: the same error, the same output,
the same estimator state afterwards.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pybullet_data
import pytest

from mic_controller.core import estimator as estimator_module
from mic_controller.core import tick_kernel
from mic_controller.core.arm_model import ArmModel
from mic_controller.core.estimator import ContactEstimator
from mic_controller.core.impedance import ImpedanceGains
from mic_controller.core.laws import (
    ArmState,
    ControllerInput,
    ControlOutput,
    CooperativeController,
    Grasp,
    Law,
    NonFiniteEffortError,
    ObjectState,
    SqueezeSetpoint,
)
from mic_controller.core.object_dynamics import RigidObject
from mic_controller.core.spatial import rotation_from_vector, rotation_vector
from mic_controller.core.trajectory import RigidMotion

IIWA = os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf")
EE = "lbr_iiwa_link_7"
PRISMATIC = Path(__file__).resolve().parents[2] / "config" / "urdf" / "prismatic_1dof.urdf"
BOX = RigidObject.create(2.0, np.diag([0.0133, 0.0217, 0.0217]))
HOME = np.array([0.0, 0.0, 0.6])
GRASPS = [
    Grasp.create([-0.15, 0.0, 0.0], rotation_from_vector([0.0, np.pi / 2, 0.0])),
    Grasp.create([0.15, 0.0, 0.0], rotation_from_vector([0.0, -np.pi / 2, 0.0])),
]
OBJECT_GAINS = ImpedanceGains.from_values(
    [4.0, 4.0, 4.0, 0.1, 0.1, 0.1], [80.0] * 3 + [2.0] * 3, [400.0] * 3 + [10.0] * 3
)
EE_GAINS = ImpedanceGains.from_values(
    [2.0, 2.0, 2.0, 0.05, 0.05, 0.05], [60.0] * 3 + [1.5] * 3, [800.0] * 3 + [20.0] * 3
)
SQUEEZE = SqueezeSetpoint(((0, 1),), (10.0,))
SEED_Q = np.array([0.0, 0.7, 0.0, -1.3, 0.0, 0.9, 0.0])
IIWA_JOINTS = [f"J{i}" for i in range(7)]


def iiwa_arms(
    joint_names: list[str] | None = None, tool: bool = False, task_axes: list[int] | None = None
) -> list[ArmModel]:
    offset: dict[str, Any] = {"ee_offset_position": [0.0, 0.0, 0.05]} if tool else {}
    arms = [
        ArmModel(
            IIWA,
            EE,
            joint_names,
            base_position=[-0.8, 0.0, 0.0],
            task_axes=task_axes,
            posture_stiffness=20.0,
            posture_damping=4.0,
            **offset,
        ),
        ArmModel(
            IIWA,
            EE,
            joint_names,
            base_position=[0.8, 0.0, 0.0],
            base_rotation=rotation_from_vector([0, 0, np.pi]),
            task_axes=task_axes,
            posture_stiffness=20.0,
            posture_damping=4.0,
            **offset,
        ),
    ]
    for arm, grasp in zip(arms, GRASPS, strict=True):
        arm.rest_q = _ik(arm, HOME + grasp.r_com_to_grasp_body, grasp.rotation_object_to_grasp)
    return arms


def _ik(arm: ArmModel, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    q = SEED_Q[: arm.nv].copy()
    for _ in range(200):
        terms = arm.compute(q, np.zeros(arm.nv))
        err = np.concatenate(
            [position - terms.position, rotation_vector(rotation @ terms.rotation.T)]
        )
        if np.abs(err).max() < 1e-11:
            break
        J = terms.jacobian
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
    return q


def make_pair(
    arms: Callable[[], list[ArmModel]] = iiwa_arms,
    law: Law = Law.MIC,
    mode: str = "fd1",
    squeeze: SqueezeSetpoint | None = None,
    grasps: list[Grasp] | None = None,
    filter_hz: float | None = None,
) -> tuple[CooperativeController, CooperativeController]:
    """The same controller twice: compiled, and the numpy reference."""

    def build(compiled: bool) -> CooperativeController:
        return CooperativeController(
            arms(),
            BOX,
            GRASPS if grasps is None else grasps,
            OBJECT_GAINS,
            EE_GAINS,
            ContactEstimator(BOX, mode, filter_cutoff_hz=filter_hz),
            law,
            squeeze=squeeze or SqueezeSetpoint(),
            compiled=compiled,
        )

    return build(True), build(False)


def inputs(
    controller: CooperativeController, ticks: int, seed: int = 0
) -> Iterator[ControllerInput]:
    """Measurements near the grasp posture, wandering tick to tick; a desired motion that
    rotates; wrist wrenches carrying the box; an exact contact wrench for mode exact."""
    rng = np.random.default_rng(seed)
    rest = [arm.rest_q for arm in controller.arms]
    for k in range(ticks):
        t = 1e-3 * (k + 1)
        rotation = rotation_from_vector(0.05 * np.sin([t * 40, t * 30 + 1, t * 20 + 2]))
        desired = RigidMotion(
            HOME + 0.01 * rng.normal(size=3),
            rotation_from_vector(0.03 * rng.normal(size=3)),
            0.1 * rng.normal(size=6),
            rng.normal(size=6),
        )
        obj = ObjectState(HOME + 0.005 * rng.normal(size=3), rotation, 0.1 * rng.normal(size=6))
        arms = [
            ArmState(
                q + 0.02 * rng.normal(size=q.shape),
                0.1 * rng.normal(size=q.shape),
                np.array([0.0, 0.0, 9.8, 0.0, 0.0, 0.0]) + rng.normal(size=6),
            )
            for q in rest
        ]
        yield ControllerInput(t, obj, arms, desired, rng.normal(size=6))


def assert_same(compiled: ControlOutput, reference: ControlOutput) -> None:
    for name in ("efforts", "efforts_unsaturated", "saturated"):
        for a, b in zip(getattr(compiled, name), getattr(reference, name), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=name)
    for field in dataclasses.fields(compiled.diagnostics):
        a, b = getattr(compiled.diagnostics, field.name), getattr(reference.diagnostics, field.name)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=field.name)


def run_both(
    pair: tuple[CooperativeController, CooperativeController],
    ticks: int = 12,
    seed: int = 0,
    expect_kernel: bool = True,
) -> None:
    """Step both controllers on the same inputs; the compiled one through the kernel (or,
    with ``expect_kernel`` False, through the reference) on every tick."""
    compiled, reference = pair
    for inp in inputs(reference, ticks, seed):
        kernel_output = compiled._compiled_step(inp)
        assert (kernel_output is not None) == expect_kernel
        out = kernel_output if kernel_output is not None else compiled.step(inp)
        assert_same(out, reference.step(inp))


@pytest.mark.parametrize("law", list(Law))
@pytest.mark.parametrize("mode", ["exact", "fd1", "fd2", "fd3", "desired", "commanded", "observer"])
def test_every_law_and_estimator_mode_agrees_with_the_reference(law: Law, mode: str) -> None:
    run_both(make_pair(law=law, mode=mode))


@pytest.mark.parametrize("law", list(Law))
def test_a_squeeze_setpoint_agrees_with_the_reference(law: Law) -> None:
    run_both(make_pair(law=law, mode="exact", squeeze=SQUEEZE))


def test_joints_in_another_order_and_a_tool_frame_agree_with_the_reference() -> None:
    order = [f"lbr_iiwa_joint_{i}" for i in (3, 1, 7, 2, 5, 4, 6)]
    run_both(make_pair(lambda: iiwa_arms(joint_names=order, tool=True), squeeze=SQUEEZE))


def test_a_subset_of_task_axes_agrees_with_the_reference() -> None:
    run_both(make_pair(lambda: iiwa_arms(task_axes=[0, 2, 4]), law=Law.MIC))


def test_one_dof_arms_agree_with_the_reference() -> None:
    """The paper's prismatic arm (one task axis, one joint, no posture)."""

    def arms() -> list[ArmModel]:
        return [
            ArmModel(PRISMATIC, "ee", task_axes=[0], base_position=[-0.5, 0.0, 0.0]),
            ArmModel(
                PRISMATIC,
                "ee",
                task_axes=[0],
                base_position=[0.5, 0.0, 0.0],
                base_rotation=rotation_from_vector([0, 0, np.pi]),
            ),
        ]

    turned = rotation_from_vector([0.0, 0.0, np.pi])  # the right arm's frame faces the box
    grasps = [Grasp.create([-0.15, 0.0, 0.0]), Grasp.create([0.15, 0.0, 0.0], turned)]
    for law in Law:
        run_both(make_pair(arms, law=law, mode="exact", grasps=grasps))
    for law in Law:  # one arm alone, as in the paper's case study
        run_both(make_pair(lambda: arms()[:1], law=law, mode="fd1", grasps=grasps[:1]))


def test_the_kernels_fd1_difference_is_the_estimators_to_the_bit() -> None:
    """Mode fd1's Eq. 20 is taken in the kernel: the same estimate as the estimator's numpy
    (zero on the first tick and after time went back), and the same efforts."""
    compiled, reference = make_pair(mode="fd1")
    ticks = list(inputs(reference, 4))
    for inp in [*ticks, ticks[0], ticks[1]]:  # back to the start: the history restarts
        out = compiled._compiled_step(inp)
        assert out is not None
        assert_same(out, reference.step(inp))
        np.testing.assert_array_equal(
            compiled.estimator.last_acceleration, reference.estimator.last_acceleration
        )


@pytest.mark.parametrize("mode", ["fd1", "observer"])
def test_a_filtered_estimator_takes_the_reference(mode: str) -> None:
    run_both(make_pair(mode=mode, filter_hz=50.0), expect_kernel=False)


def assert_same_observer(compiled: CooperativeController, reference: CooperativeController) -> None:
    """The two controllers' observer states (K_O, p_0, S, r_{k-1}) agree to rounding."""
    np.testing.assert_allclose(
        compiled.estimator.observer_state,
        reference.estimator.observer_state,
        rtol=1e-12,
        atol=1e-12,
        err_msg="observer state",
    )


def test_the_kernels_observer_is_the_estimators_through_restarts_and_fallbacks() -> None:
    """Mode observer's update is the kernel's: the same estimate and observer state as the
    estimator's numpy, tick after tick (r far from zero), through a gap in the samples longer
    than 1 / K_O, a reset(), a restart of the sensor stream (time back to the start) and
    ticks the reference computes for the compiled controller (a singular arm, a half-turn
    error): its state carries on from either path."""
    compiled, reference = make_pair(mode="observer")
    ticks = list(inputs(reference, 100))
    singular = _bad(ticks[41], q=np.zeros(7))  # the reference's damped inverse
    half_turn = dataclasses.replace(
        ticks[42],
        desired=dataclasses.replace(
            ticks[42].desired,
            rotation=ticks[42].object.rotation @ rotation_from_vector([0.0, 0.0, 3.13]),
        ),
    )
    plan: list[tuple[ControllerInput | None, bool]] = [(inp, True) for inp in ticks[:40]]
    plan += [(ticks[40], True), (singular, False), (half_turn, False)]
    plan += [(inp, True) for inp in ticks[43:55]]
    plan += [(inp, True) for inp in ticks[62:70]]  # a gap of 8 ms, K_O dt > 1
    plan += [(None, True)]  # reset()
    plan += [(inp, True) for inp in ticks[70:85]]
    plan += [(inp, True) for inp in ticks[:15]]  # time back to the start: a restart
    plan += [(inp, True) for inp in ticks[15:30]]
    started = 0
    for inp, by_kernel in plan:
        if inp is None:
            for c in (compiled, reference):
                c.reset()
            assert_same_observer(compiled, reference)
            continue
        output = compiled._compiled_step(inp)
        assert (output is not None) == by_kernel
        if output is None:
            output = compiled.step(inp)
        assert_same(output, reference.step(inp))
        assert_same_observer(compiled, reference)
        if not output.diagnostics.contact_wrench_estimated.any():
            started += 1  # r = 0: the observer (re)started at this sample
    assert started == 3  # the first tick, after reset(), after time went back
    assert np.abs(reference.estimator.observer_state[-6:]).max() > 1.0  # r is not trivial
    assert compiled.reference_ticks == 2


def test_the_observer_state_layout_is_the_kernels() -> None:
    """The estimator's observer state is the array the kernel reads (K_O, p_0, S, r) and the
    one it writes after the gain (OBSERVER_STATE)."""
    assert estimator_module.OBSERVER_SIZE == tick_kernel.OBSERVER_SIZE
    assert estimator_module.OBSERVER_P0 == 1
    state = tick_kernel.OBSERVER_STATE
    assert state.stop - state.start == tick_kernel.OBSERVER_SIZE - 1
    assert state.stop <= tick_kernel.OBJECT


def test_edits_between_ticks_reach_the_compiled_tick() -> None:
    """Limits, posture and grasps may be changed at any time, as for the reference."""
    pair = make_pair(mode="exact", squeeze=SQUEEZE)
    run_both(pair, ticks=3)
    for c in pair:
        c.arms[0].effort_limits[:] = 5.0  # in place
        c.arms[1].rest_q = c.arms[1].rest_q + 0.1  # replaced
        c.arms[1].posture_stiffness = 50.0
        c.grasps = [GRASPS[0], Grasp.create([0.15, 0.02, 0.0], GRASPS[1].rotation_object_to_grasp)]
    run_both(pair, ticks=3, seed=1)
    assert pair[0].step(next(inputs(pair[0], 1))).any_saturated


@pytest.mark.parametrize("value", [0.03, -0.0, np.nan])
def test_a_grasp_point_edited_in_place_reaches_the_compiled_tick(value: float) -> None:
    """The kernel compares the grasp points with those the body-frame distribution was
    solved for (GRASP_CHANGED): an edit is solved again and computed by the kernel in the
    same tick; -0.0 for 0.0 compares equal (the distribution is the same, not solved again);
    a NaN gets the reference's error."""
    grasps = [Grasp(g.r_com_to_grasp_body.copy(), g.rotation_object_to_grasp) for g in GRASPS]
    pair = make_pair(mode="exact", squeeze=SQUEEZE, grasps=grasps)
    run_both(pair, ticks=2)
    inp = next(inputs(pair[1], 1, seed=3))
    grasps[1].r_com_to_grasp_body[1] = value  # both controllers hold these grasps
    if np.isnan(value):
        messages = []
        for c in pair:
            with pytest.raises(ValueError) as info:
                c.step(inp)
            messages.append(str(info.value))
        assert messages[0] == messages[1]
        return
    output = pair[0]._compiled_step(inp)
    assert output is not None
    assert_same(output, pair[1].step(inp))


def test_arms_replaced_by_as_many_with_other_joints_agree_with_the_reference() -> None:
    """The kernel's output buffer follows the arms: two 7-DOF arms, then two 1-DOF ones."""
    pair = make_pair(mode="exact")
    run_both(pair, ticks=2)
    turned = rotation_from_vector([0.0, 0.0, np.pi])
    for c in pair:
        c.arms = [
            ArmModel(PRISMATIC, "ee", task_axes=[0], base_position=[-0.5, 0.0, 0.0]),
            ArmModel(
                PRISMATIC, "ee", task_axes=[0], base_position=[0.5, 0.0, 0.0], base_rotation=turned
            ),
        ]
        c.grasps = [Grasp.create([-0.15, 0.0, 0.0]), Grasp.create([0.15, 0.0, 0.0], turned)]
    run_both(pair, ticks=3, seed=2)


_ARM_FIELDS = ("q", "wrench_on_object")


def _bad(inp: ControllerInput, **changes: Any) -> ControllerInput:
    """``inp`` with fields of its object state, of the second arm's state (_ARM_FIELDS) or,
    prefixed ``desired_``, of the desired motion replaced."""
    arm = {k: v for k, v in changes.items() if k in _ARM_FIELDS}
    desired = {k[8:]: v for k, v in changes.items() if k.startswith("desired_")}
    obj = {k: v for k, v in changes.items() if k not in arm and not k.startswith("desired_")}
    arms = list(inp.arms)
    arms[1] = dataclasses.replace(arms[1], **arm)
    return dataclasses.replace(
        inp,
        object=dataclasses.replace(inp.object, **obj),
        arms=arms,
        desired=dataclasses.replace(inp.desired, **desired),
    )


@pytest.mark.parametrize(
    "changes",
    [
        {"twist": np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0])},
        {"position": np.zeros(4)},
        {"position": [0.0, 0.0, 0.6]},
        {"rotation": np.diag([1.0, 1.0, -1.0])},
        {"rotation": 2.0 * np.eye(3)},
        {"q": np.full(7, np.inf)},
        {"q": np.zeros(6)},
        {"q": np.zeros(7, dtype=np.float32)},
        {"twist": [0.0, 0.0, 0.1, 0.0, 0.0, 0.0]},  # fd1's difference is the kernel's
        {"twist": np.full(6, 0.1, dtype=np.float32)},
        # The kernel's entry point reads arrays of 8-byte items of any dtype and of any
        # number of dimensions as its signature says: each checked before it.
        {"twist": np.arange(6)},
        {"twist": np.full(6, 0.1, dtype=">f8")},
        {"twist": np.zeros((6, 1))},
        {"position": np.array([[0.0, 0.0, 0.6]])},
        {"rotation": np.eye(3).reshape(3, 3, 1)},
        {"rotation": np.eye(3).ravel()},
        {"desired_accel": np.zeros((1, 6))},
        {"desired_rotation": np.eye(3, dtype=np.int64)},
        {"wrench_on_object": np.zeros((6, 1))},
        {"wrench_on_object": np.full(6, 3)},
        {"q": np.ones(7, dtype=np.int64)},
    ],
    ids=[
        "nan",
        "shape",
        "list",
        "reflection",
        "not-a-rotation",
        "inf-q",
        "short-q",
        "float32",
        "list-twist",
        "float32-twist",
        "int64-twist",
        "big-endian-twist",
        "2d-twist",
        "2d-position",
        "3d-rotation",
        "1d-rotation",
        "2d-desired-accel",
        "int64-desired-rotation",
        "2d-wrench",
        "int64-wrench",
        "int64-q",
    ],
)
@pytest.mark.parametrize("mode", ["fd1", "observer"])
def test_bad_input_gets_the_reference_error_and_leaves_the_estimator_as_it_was(
    changes: dict[str, Any], mode: str
) -> None:
    compiled, reference = make_pair(mode=mode)
    good = list(inputs(reference, 4))
    for inp in good[:2]:
        assert_same(compiled.step(inp), reference.step(inp))
    bad = _bad(good[2], **changes)
    assert compiled._compiled_step(bad) is None  # declined, the estimator as it was
    errors: list[str | None] = []
    outputs = []
    for c in (compiled, reference):
        try:
            outputs.append(c.step(bad))
            errors.append(None)
        except ValueError as exc:
            errors.append(str(exc))
    assert errors[0] == errors[1]
    if len(outputs) == 2:  # what the reference takes, it computes: the compiled tick too
        assert_same(outputs[0], outputs[1])
    assert_same(compiled.step(good[3]), reference.step(good[3]))  # the same history
    if mode == "observer":
        assert_same_observer(compiled, reference)


@pytest.mark.parametrize(
    "where",
    ["grasp-r-2d", "grasp-rotation-int64", "grasp-rotation-1d", "history-twist-2d"],
)
def test_arrays_the_entry_point_would_misread_leave_the_tick_to_the_reference(where: str) -> None:
    """The grasps and the estimator's last sample reach the kernel's entry point too, which
    checks no dtype and no number of dimensions (tick_kernel.compile_for): the controller
    declines such a tick, and the reference computes it or names the array."""
    compiled, reference = make_pair(mode="fd1")
    good = list(inputs(reference, 3))
    for inp in good[:2]:
        assert_same(compiled.step(inp), reference.step(inp))
    for c in (compiled, reference):
        if where == "history-twist-2d":  # what a caller of estimator.estimate() may leave
            last = c.estimator._history[-1]
            c.estimator._history[-1] = last._replace(twist=last.twist.reshape(6, 1))
        else:
            r, R = GRASPS[1].r_com_to_grasp_body, GRASPS[1].rotation_object_to_grasp
            if where == "grasp-r-2d":
                r = r.reshape(1, 3)
            else:
                R = np.eye(3, dtype=np.int64) if where == "grasp-rotation-int64" else R.ravel()
            c.grasps = [GRASPS[0], Grasp(r, R)]  # the dataclass as it is, unchecked
    assert compiled._compiled_step(good[2]) is None
    results: list[ControlOutput | str] = []
    for c in (compiled, reference):
        try:
            results.append(c.step(good[2]))
        except ValueError as exc:
            results.append(str(exc))
    if isinstance(results[0], ControlOutput) and isinstance(results[1], ControlOutput):
        assert_same(results[0], results[1])
    else:
        assert results[0] == results[1]


def test_a_grasp_point_of_an_ndarray_subclass_is_left_to_the_reference() -> None:
    """_body_frame takes only an ndarray: a subclass (a masked array, say) holding a new
    point leaves the tick to the reference, which solves Eq. 9 at the measured rotation --
    not a retry after retry of the compiled tick."""
    compiled, reference = make_pair(mode="exact")
    good = list(inputs(reference, 3))
    for inp in good[:2]:
        assert_same(compiled.step(inp), reference.step(inp))
    moved = np.ma.masked_array(GRASPS[1].r_com_to_grasp_body + np.array([0.0, 0.03, 0.0]))
    for c in (compiled, reference):
        c.grasps = [GRASPS[0], Grasp(moved, GRASPS[1].rotation_object_to_grasp)]
    assert compiled._compiled_step(good[2]) is None
    assert_same(compiled.step(good[2]), reference.step(good[2]))


@pytest.mark.parametrize(
    "gains",
    [
        ImpedanceGains(  # the dataclass as it is, unchecked
            np.eye(6, dtype=np.int64),
            np.round(EE_GAINS.k_d).astype(np.int64),
            np.round(EE_GAINS.k_p).astype(np.int64),
            np.eye(6, dtype=np.int64),
        ),
        ImpedanceGains(EE_GAINS.m_des, EE_GAINS.k_d, EE_GAINS.k_p, EE_GAINS.m_des_inv[..., None]),
    ],
    ids=["int64", "3d"],
)
def test_gains_the_entry_point_would_misread_are_left_to_the_reference(
    gains: ImpedanceGains,
) -> None:
    """Gains built without from_values are packed into the kernel's impedances as they
    are: of another dtype or of other dimensions, the controller does not call the kernel
    (the reference computes them or names them)."""
    compiled, reference = make_pair(mode="exact")
    inp = next(inputs(reference, 1))
    results: list[ControlOutput | str] = []
    for c in (compiled, reference):
        c.ee_gains = gains
        if gains.m_des_inv.dtype != np.float64:  # np.stack promotes to the widest of them
            c.object_gains = gains
        try:
            results.append(c.step(inp))
        except ValueError as exc:
            results.append(str(exc))
    assert compiled._compiled_step(inp) is None
    if isinstance(results[0], ControlOutput) and isinstance(results[1], ControlOutput):
        assert_same(results[0], results[1])
    else:
        assert results[0] == results[1]


def test_read_only_measurements_are_computed_by_the_kernel() -> None:
    """Arrays a caller cannot write (views of a message's buffer, say): the kernel reads
    them and writes only its output buffers."""
    compiled, reference = make_pair(mode="fd1")
    for inp in inputs(reference, 3):
        o = inp.object
        given = [o.position, o.rotation, o.twist, *(x for s in inp.arms for x in (s.q, s.qdot))]
        for a in given:
            a.setflags(write=False)
        kept = [a.copy() for a in given]
        output = compiled._compiled_step(inp)
        assert output is not None
        assert_same(output, reference.step(inp))
        for a, b in zip(given, kept, strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_reflected_rotation_is_solved_at_the_measured_rotation_like_the_reference() -> None:
    """A rotation orthonormal to 1e-9 but not to rounding: the body-frame distribution does
    not apply, the reference solves Eq. 9 at R; the compiled controller gives the same."""
    compiled, reference = make_pair(mode="exact")
    inp = next(inputs(reference, 1))
    R = inp.object.rotation @ rotation_from_vector([1e-9, 0.0, 0.0]) + 1e-10 * np.eye(3)
    inp = _bad(inp, rotation=R)
    assert compiled._compiled_step(inp) is None
    assert_same(compiled.step(inp), reference.step(inp))


def test_a_singular_arm_is_damped_as_by_the_reference() -> None:
    compiled, reference = make_pair(mode="exact")
    inp = next(inputs(reference, 1))
    stretched = _bad(inp, q=np.zeros(7))  # the iiwa straight up: J H^-1 J^T is singular
    assert compiled._compiled_step(stretched) is None
    out = compiled.step(stretched)
    assert out.diagnostics.jacobian_damped
    assert_same(out, reference.step(stretched))


def test_a_half_turn_orientation_error_is_decided_by_the_reference() -> None:
    compiled, reference = make_pair(mode="exact")
    inp = next(inputs(reference, 1))
    flipped = dataclasses.replace(
        inp,
        desired=dataclasses.replace(
            inp.desired, rotation=inp.object.rotation @ rotation_from_vector([0.0, 0.0, 3.13])
        ),
    )
    assert compiled._compiled_step(flipped) is None
    assert_same(compiled.step(flipped), reference.step(flipped))


def test_a_non_finite_effort_raises_as_in_the_reference() -> None:
    compiled, reference = make_pair(mode="exact")
    inp = next(inputs(reference, 1))
    messages = []
    for c in (compiled, reference):
        c.arms[1].rest_q = np.full(7, 1e308)  # finite, but the posture torque overflows
        c.arms[1].posture_stiffness = 10.0
        with (
            pytest.raises(NonFiniteEffortError) as info,
            np.errstate(over="ignore", invalid="ignore"),
        ):
            c.step(inp)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


def test_the_kernel_outputs_are_fresh_arrays_every_tick() -> None:
    """A caller may keep a tick's output: the next tick must not overwrite it."""
    compiled, _ = make_pair(mode="exact")
    ticks = list(inputs(compiled, 2))
    first = compiled.step(ticks[0])
    kept = [e.copy() for e in first.efforts], first.diagnostics.ee_error.copy()
    compiled.step(ticks[1])
    for a, b in zip(first.efforts, kept[0], strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(first.diagnostics.ee_error, kept[1])


@pytest.mark.parametrize(
    ("at", "value"),
    [(0, 6.0), (1, 0.0), (1, 7.0), (1, 2.5), (4, 7.0), (4, 0.5), (4, np.nan), (11, 6.0)],
    ids=["nv", "no-axis", "seven-axes", "half-axis", "index", "half-index", "nan", "axis"],
)
def test_arm_constants_the_kernel_cannot_index_are_refused(at: int, value: float) -> None:
    """ArmModel.kernel_constants heads nv and the number of task axes, then the joint
    indices and the axes (iiwa: index 4 is the first joint's, 11 the first axis'): numba does
    not check bounds, so the kernel checks them and leaves the tick to the reference."""
    compiled, _ = make_pair(mode="exact")
    inp = next(inputs(compiled, 1))
    assert compiled._compiled_step(inp) is not None
    compiled.arms[1]._constants[at] = value  # the array kernel_constants views (read-only)
    assert compiled._compiled_step(inp) is None


# The kernel's leading arguments, before the per-arm tuples (tick_kernel.PER_ARM).
_LEADING = list(inspect.signature(tick_kernel.tick.py_func).parameters)[: -len(tick_kernel.PER_ARM)]


@pytest.mark.parametrize(
    ("name", "bad"),
    [
        ("object_model", np.zeros((3, 3))),
        ("observer", np.zeros(tick_kernel.OBSERVER_SIZE - 1)),
        ("impedances", np.zeros((5, 6, 6))),
        ("pose", np.zeros((3, 4))),
        ("jdot_qdot", np.zeros(5)),
        ("jacobian", np.zeros((5, 7))),
        ("mass_matrix_inv", np.zeros((6, 6))),
        ("bias", np.zeros(6)),
    ],
)
def test_the_kernel_refuses_what_it_would_index_out_of_bounds(
    name: str, bad: np.ndarray, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The arrays the controller packs or Pinocchio gives are checked too (numba does not
    check bounds): a wrong shape is BAD_SHAPE, never a read past an array."""
    compiled, _ = make_pair(mode="exact")
    captured: list[tuple[Any, ...]] = []
    kernel = tick_kernel.tick

    def spy(*args: Any) -> int:
        captured.append(args)
        return int(kernel(*args))

    # In place of the entry point (the spy calls the dispatcher, which checks types).
    monkeypatch.setitem(tick_kernel._compiled, len(compiled.arms), spy)
    assert compiled._compiled_step(next(inputs(compiled, 1))) is not None
    args = list(captured[0])
    assert len(args) == len(_LEADING) + len(tick_kernel.PER_ARM)
    if name in _LEADING:
        args[_LEADING.index(name)] = bad
    else:
        at = len(_LEADING) + tick_kernel.PER_ARM.index(name)
        args[at] = (args[at][0], bad)
    assert kernel(*args) == tick_kernel.BAD_SHAPE


def test_the_signature_is_compiled_once_per_arm_count() -> None:
    make_pair()
    assert 2 in tick_kernel._compiled
    assert len(tick_kernel.tick.signatures) == len(tick_kernel._compiled)
