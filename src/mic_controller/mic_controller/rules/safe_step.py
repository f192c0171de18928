"""One tick of the law with its safe output: never a non-finite effort, never an exception.

The law runs only on fresh inputs. Otherwise -- an input stale or missing, the law refusing
its input, a non-finite effort -- each arm gets its gravity compensation (clipped to its
effort limits; zeros if even that fails), and the tick's status says why. After a tick that
did not run the law, the law starts afresh (its estimator's history spans the gap).

The status bits are those of mic_msgs/MicState (a test holds them equal).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mic_controller.core.laws import (
    ControllerInput,
    ControlOutput,
    CooperativeController,
    NonFiniteEffortError,
)
from mic_controller.core.validation import all_finite
from mic_controller.rules.log import Log

STATUS_STALE_SENSORS = 1
STATUS_INPUT_REJECTED = 2
STATUS_EFFORT_SATURATED = 4
STATUS_GRASP_REGULARIZED = 8
STATUS_JACOBIAN_DAMPED = 16
STATUS_NONFINITE_OUTPUT = 32
STATUS_HOLD = 64  # not the law's efforts alone: waiting for the grasps, a ramp, a stop's hold


@dataclass
class StepResult:
    """A tick's efforts per arm [N m or N, each arm's joint order], the law's output (None for
    the safe output) and the status bits decided before the output's own (see
    :func:`output_status`)."""

    efforts: list[np.ndarray]
    output: ControlOutput | None
    status: int


class SafeStep:
    """The law of ``controller``, with the safe output."""

    def __init__(self, controller: CooperativeController, log: Log) -> None:
        self.controller = controller
        self.log = log
        self.nonfinite_efforts = 0
        self._interrupted = False
        self._told_reference = False

    def gravity(self, arms_q: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Gravity compensation of each arm at ``arms_q`` [rad], clipped to its effort limits
        (a limit of 0: none); zeros for an arm whose model refuses ``q``."""
        efforts = []
        for arm, q in zip(self.controller.arms, arms_q, strict=True):
            try:
                tau = arm.gravity_torque(q)
            except ValueError:
                tau = np.zeros(arm.nv)
            limit = arm.effort_limits
            efforts.append(np.where(limit > 0, np.clip(tau, -limit, limit), tau))
        return efforts

    def reset(self) -> None:
        """Start the law afresh (a restarted sensor stream)."""
        self.controller.reset()

    def step(
        self,
        inputs: Callable[[], ControllerInput],
        arms_q: Sequence[np.ndarray],
        stale: bool,
        stamp_ns: int,
    ) -> StepResult:
        """The tick at sensor time ``stamp_ns``: the law on ``inputs()`` unless ``stale``."""
        status = 0
        output: ControlOutput | None = None
        if stale:
            status |= STATUS_STALE_SENSORS
            efforts = self.gravity(arms_q)
        else:
            if self._interrupted:
                self.controller.reset()
                self._interrupted = False
            try:
                output = self.controller.step(inputs())
                efforts = output.efforts
                if self.controller.reference_ticks and not self._told_reference:
                    self._told_reference = True
                    self.log.info(
                        f"tick at {stamp_ns * 1e-9:.3f} s computed by the numpy reference: the "
                        "compiled tick does not cover it (core.tick_kernel); further ones are "
                        "not logged"
                    )
            except NonFiniteEffortError as exc:
                status |= STATUS_NONFINITE_OUTPUT
                self.nonfinite_efforts += 1
                self.log.error(
                    f"{exc}: sending gravity compensation instead", throttle_duration_sec=1.0
                )
                efforts = self.gravity(arms_q)
            except ValueError as exc:
                status |= STATUS_INPUT_REJECTED
                self.log.error(f"tick refused: {exc}", throttle_duration_sec=1.0)
                efforts = self.gravity(arms_q)
            except Exception as exc:  # a controller must not die of one bad tick
                status |= STATUS_INPUT_REJECTED
                self.log.error(
                    f"tick failed ({type(exc).__name__}: {exc}): sending gravity compensation",
                    throttle_duration_sec=1.0,
                )
                efforts = self.gravity(arms_q)
        if output is None:
            self._interrupted = True
        if not all(all_finite(e) for e in efforts):  # the last guard before the wire
            status |= STATUS_NONFINITE_OUTPUT
            efforts = [np.zeros_like(e) for e in efforts]
        return StepResult(efforts, output, status)
