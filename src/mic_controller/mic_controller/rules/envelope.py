"""How the law's efforts are let onto the robot: a safe start, ramps, a stop to a gravity hold,
and arms whose own controller compensates gravity.

Phases, in sensor time (each tick's stamp):

- ``waiting``: the law does not command until every end-effector is within
  ``grasp_tolerance_m`` / ``grasp_tolerance_rad`` of its grasp on the measured object (its pose
  from forward kinematics against the object's pose composed with the grasp, on the arm's task
  axes); meanwhile each arm gets its gravity compensation, and each arm that is off is named
  once, with by how much.
- ``ramp-in``: for ``ramp_in_s`` the efforts go from gravity compensation to the law's:
  g + a (tau_law - g), a rising linearly from 0 to 1.
- ``running``: the law's efforts, unchanged.
- ``ramp-out`` (after :meth:`Envelope.stop`): for ``ramp_out_s``, a falling from 1 to 0.
- ``holding``: gravity compensation, until :meth:`Envelope.resume` (then ``waiting`` again).

A zero ramp skips its phase. An arm with ``compensates_gravity`` (Franka FCI, KUKA FRI in
torque mode: the robot adds its own gravity torque to what it is sent) gets everything above
less its own gravity torque g(q), from the controller's model, so that gravity is not added
twice. The tick's status gets ``STATUS_HOLD`` whenever the efforts are not the law's alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mic_controller.core.laws import CooperativeController, ObjectState
from mic_controller.core.spatial import pose_error
from mic_controller.rules.log import Log, Once
from mic_controller.rules.safe_step import STATUS_HOLD, SafeStep, StepResult

WAITING, RAMP_IN, RUNNING, RAMP_OUT, HOLDING = (
    "waiting",
    "ramp-in",
    "running",
    "ramp-out",
    "holding",
)


@dataclass(frozen=True)
class EnvelopeConfig:
    """Tolerances [m, rad], ramp durations [s of sensor time], and per arm (controller order)
    whether the robot compensates its own gravity."""

    grasp_tolerance_m: float = 0.02
    grasp_tolerance_rad: float = 0.1
    ramp_in_s: float = 0.0
    ramp_out_s: float = 0.0
    compensates_gravity: tuple[bool, ...] = ()

    @property
    def passes_through(self) -> bool:
        """Running, the law's efforts go out unchanged (no arm compensates gravity)."""
        return not any(self.compensates_gravity)


class Envelope:
    """The phases of one controller's output (see the module docstring)."""

    def __init__(
        self, config: EnvelopeConfig, controller: CooperativeController, law: SafeStep, log: Log
    ) -> None:
        self.config = config
        self.controller = controller
        self.law = law
        self.log = log
        self.once = Once(log)
        self.phase = WAITING
        self.blend = 0.0  # the law's share of the efforts at the last tick
        self._since_ns = 0  # when the current ramp began
        self._stop_from = 1.0  # the blend when a ramp-out began

    # ----------------------------------------------------------------- commands
    def stop(self) -> None:
        """Ramp out to a gravity hold (at once when ``ramp_out_s`` is zero)."""
        if self.phase in (RAMP_OUT, HOLDING):
            return
        self._stop_from = 1.0 if self.phase == RUNNING else self.blend
        self.phase = RAMP_OUT if self.config.ramp_out_s > 0.0 and self._stop_from > 0 else HOLDING
        self._since_ns = -1  # from the next tick's stamp
        self.log.info(
            f"stopping: {'ramping out to ' if self.phase == RAMP_OUT else ''}a gravity hold"
        )

    def resume(self) -> None:
        """After a stop: wait for the grasps, then ramp in again."""
        if self.phase in (RAMP_OUT, HOLDING):
            self.phase = WAITING
            self.once.causes.clear()
            self.log.info("resuming: the law commands once every end-effector is on its grasp")

    @property
    def held(self) -> bool:
        """Stopped and holding: nothing left to ramp."""
        return self.phase == HOLDING

    # ----------------------------------------------------------------- the tick
    def grasp_errors(
        self, arms_q: Sequence[np.ndarray], obj: ObjectState
    ) -> list[tuple[float, float]]:
        """Each end-effector's distance from its grasp on ``obj`` ([m], [rad]), on its task
        axes (translation and rotation norms of the pose error)."""
        errors = []
        for arm, q, grasp in zip(self.controller.arms, arms_q, self.controller.grasps, strict=True):
            terms = arm.compute(q, np.zeros(arm.nv))
            error = pose_error(
                obj.position + obj.rotation @ grasp.r_com_to_grasp_body,
                obj.rotation @ grasp.rotation_object_to_grasp,
                terms.position,
                terms.rotation,
            )
            on_task = np.zeros(6)
            on_task[arm.task_axes] = error[arm.task_axes]
            errors.append((float(np.linalg.norm(on_task[:3])), float(np.linalg.norm(on_task[3:]))))
        return errors

    def shape(
        self,
        stamp_ns: int,
        result: StepResult,
        arms_q: Sequence[np.ndarray],
        obj: ObjectState | None,
        arm_names: Sequence[str],
    ) -> StepResult:
        """The efforts of the tick at ``stamp_ns`` as the phase lets them out."""
        phase = self.phase
        if phase == RUNNING and self.config.passes_through:
            return result
        if phase == WAITING:
            phase = self._check_grasps(stamp_ns, arms_q, obj, arm_names)
        if phase == RUNNING:
            self.blend = 1.0
        else:
            if self._since_ns < 0:
                self._since_ns = stamp_ns
            blend = self._blend(stamp_ns)
            gravity = self.law.gravity(arms_q)
            efforts = [g + blend * (e - g) for e, g in zip(result.efforts, gravity, strict=True)]
            status = result.status | (STATUS_HOLD if blend < 1.0 else 0)
            result = StepResult(efforts, result.output, status)
        if any(self.config.compensates_gravity):
            result = self._without_own_gravity(result, arms_q)
        return result

    def _check_grasps(
        self,
        stamp_ns: int,
        arms_q: Sequence[np.ndarray],
        obj: ObjectState | None,
        arm_names: Sequence[str],
    ) -> str:
        if obj is None:
            return WAITING
        cfg = self.config
        off = [
            (name, dp, dr)
            for name, (dp, dr) in zip(arm_names, self.grasp_errors(arms_q, obj), strict=True)
            if dp > cfg.grasp_tolerance_m or dr > cfg.grasp_tolerance_rad
        ]
        for name, dp, dr in off:
            self.once.warning(
                f"off:{name}",
                f"arm {name}: its end-effector is {dp * 100:.1f} cm and {dr:.3f} rad from its "
                f"grasp (tolerance {cfg.grasp_tolerance_m * 100:g} cm, "
                f"{cfg.grasp_tolerance_rad:g} rad): holding gravity compensation, not the law",
            )
        if off:
            return WAITING
        if self.once.causes:
            self.log.info("every end-effector is on its grasp: the law takes over")
            self.once.causes.clear()
        self._since_ns = stamp_ns
        self.phase = RAMP_IN if cfg.ramp_in_s > 0.0 else RUNNING
        return self.phase

    def _blend(self, stamp_ns: int) -> float:
        """The law's share of the efforts at ``stamp_ns``; moves the phase on at a ramp's end."""
        elapsed = (stamp_ns - self._since_ns) * 1e-9
        if self.phase == RAMP_IN:
            blend = min(1.0, elapsed / self.config.ramp_in_s)
            if blend >= 1.0:
                self.phase = RUNNING
        elif self.phase == RAMP_OUT:
            blend = max(0.0, self._stop_from * (1.0 - elapsed / self.config.ramp_out_s))
            if blend <= 0.0:
                self.phase = HOLDING
                self.log.info("stopped: holding gravity compensation")
        else:  # waiting, holding
            blend = 0.0
        self.blend = blend
        return blend

    def _without_own_gravity(self, result: StepResult, arms_q: Sequence[np.ndarray]) -> StepResult:
        """Each flagged arm's efforts less its own gravity torque (zero efforts when its model
        refuses ``q``: the robot holds itself)."""
        efforts = list(result.efforts)
        for i, (arm, q, own) in enumerate(
            zip(self.controller.arms, arms_q, self.config.compensates_gravity, strict=True)
        ):
            if own:
                try:
                    efforts[i] = efforts[i] - arm.gravity_torque(q)
                except ValueError:
                    efforts[i] = np.zeros_like(efforts[i])
        return StepResult(efforts, result.output, result.status)
