"""A tick written into its serialized outgoing messages: /mic/effort_command and /mic/state.

The node builds each message once (its names and sequence lengths fixed) as a
:class:`mic_controller.wire.WireImage`; every tick only writes numbers into views of the
bytes (see :mod:`mic_controller.wire`). What goes where is decided here: the /mic/state
float64 fields in one scatter, in the order :meth:`StateImage.fill` writes them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from mic_controller.core.spatial import quaternion_from_rotation
from mic_controller.core.trajectory import RigidMotion
from mic_controller.rules.safe_step import (
    STATUS_EFFORT_SATURATED,
    STATUS_GRASP_REGULARIZED,
    STATUS_JACOBIAN_DAMPED,
    StepResult,
)
from mic_controller.wire.fields import pose_fields, twist_fields, vector3_fields, wrench_fields

if TYPE_CHECKING:
    from mic_controller.core.laws import ObjectState
    from mic_controller.wire import WireImage

_ZERO6 = np.zeros(6)


class CommandImage:
    """/mic/effort_command: its stamp and efforts as views of the image."""

    def __init__(self, image: WireImage) -> None:
        self.image = image
        self.stamp = image.stamp()
        self.effort = image.field("effort")
        self.bytes = image.tobytes()

    def fill(self, stamp_ns: int, effort: np.ndarray) -> bytes:
        self.stamp.set_ns(stamp_ns)
        self.effort[:] = effort
        self.bytes = self.image.tobytes()
        return self.bytes


class StateImage:
    """/mic/state of ``n_arms`` arms: its float64 fields as one scatter index, and views of
    the rest (and of the fields a safe-output tick keeps)."""

    def __init__(self, image: WireImage, n_arms: int) -> None:
        self.image = im = image
        n = n_arms
        self.stamp = im.stamp()
        self.tick = im.field("tick")
        self.status = im.field("status")
        self.effort_saturated = im.field("effort_saturated")
        self.grasp_condition_number = im.field("grasp_condition_number")
        self.grasp_regularization = im.field("grasp_regularization")
        self.object_pose = im.pose("object_pose")
        self.object_pose_desired = im.pose("object_pose_desired")

        # The law's diagnostics, in the order of ControlOutput's: e (position, rotation vector),
        # e' (linear, angular), F_c_hat, the object's required wrench, the damping per arm,
        # each arm's required and internal wrench, each arm's e~ (position, rotation vector).
        diagnostics = (
            vector3_fields("object_position_error")
            + vector3_fields("object_orientation_error")
            + twist_fields("object_twist_error")
            + wrench_fields("contact_wrench_estimated")
            + wrench_fields("object_wrench_required")
            + ["jacobian_damping"]
            + [f for i in range(n) for f in wrench_fields(f"ee_wrench_required[{i}]")]
            + [f for i in range(n) for f in wrench_fields(f"ee_wrench_internal[{i}]")]
            + [
                f
                for i in range(n)
                for field in ("ee_position_error", "ee_orientation_error")
                for f in vector3_fields(f"{field}[{i}]")
            ]
        )
        # What fill writes each tick, in its order: the efforts commanded, the measured and
        # desired poses, each arm's measured wrench, the efforts the law computed, its
        # diagnostics, then compute_time_s and the grasp's two numbers.
        self.index = im.float64_index(
            ["effort_commanded"]
            + pose_fields("object_pose")
            + pose_fields("object_pose_desired")
            + [f for i in range(n) for f in wrench_fields(f"ee_wrench_measured[{i}]")]
            + ["effort_unsaturated"]
            + diagnostics
            + ["compute_time_s", "grasp_condition_number", "grasp_regularization"]
        )
        self.words = im.float64_words()
        self.zero_diagnostics = np.zeros(im.float64_index(diagnostics).size)

    def fill(
        self,
        stamp_ns: int,
        tick: int,
        effort: np.ndarray,
        result: StepResult,
        compute_s: float,
        measured: ObjectState | None,
        desired: RigidMotion | None,
        wrenches: Sequence[Any],
    ) -> bytes:
        """Write the tick: ``effort`` commanded (every arm's), the measured object (None: the
        pose stays as it was), the desired motion, each arm's measured wrench (None: zeros).
        Returns the message's bytes."""
        v = self
        v.stamp.set_ns(stamp_ns)
        v.tick[0] = tick
        values = [effort]
        if measured is None:
            values.append(v.object_pose.copy())
        else:
            values += [measured.position, quaternion_from_rotation(measured.rotation)]
        if desired is None:
            values.append(v.object_pose_desired.copy())
        else:
            values += [desired.position, quaternion_from_rotation(desired.rotation)]
        for w in wrenches:
            values.append(w if w is not None else _ZERO6)
        output, status = result.output, result.status
        if output is None:  # safe output: no law ran, its diagnostics are zero
            v.status[0] = status
            v.effort_saturated[:] = False
            values += [effort, v.zero_diagnostics]
            values.append(
                np.array([compute_s, v.grasp_condition_number[0], v.grasp_regularization[0]])
            )
        else:
            d = output.diagnostics
            saturated = np.concatenate(output.saturated)
            if saturated.any():
                status |= STATUS_EFFORT_SATURATED
            if d.grasp_regularized:
                status |= STATUS_GRASP_REGULARIZED
            if d.jacobian_damped:
                status |= STATUS_JACOBIAN_DAMPED
            v.status[0] = status
            v.effort_saturated[:] = saturated
            values += output.efforts_unsaturated
            values += [
                d.object_error,
                d.object_error_rate,
                d.contact_wrench_estimated,
                d.object_wrench_required,
                d.jacobian_damping,
                d.ee_wrench_required.reshape(-1),
                d.ee_wrench_internal.reshape(-1),
                d.ee_error.reshape(-1),
                np.array([compute_s, d.grasp_condition_number, d.grasp_regularization]),
            ]
        v.words[v.index] = np.concatenate(values)
        return self.image.tobytes()
