"""What a control tick takes and returns: the types of :class:`~.laws.CooperativeController`.

The law and its settings (:class:`Law`, :class:`Grasp`, :class:`SqueezeSetpoint`), one tick's
measurements and references (:class:`ControllerInput`, :class:`ObjectState`, :class:`ArmState`)
and its results (:class:`ControlOutput`, :class:`Diagnostics`). Their own module because both
ways of computing a tick use them: the numpy reference (``laws.py``) and the adapter of the
compiled tick (``kernel_adapter.py``), which ``laws.py`` builds on. ``laws.py`` re-exports
them: ``from mic_controller.core.laws import ...`` is how the rest of the suite imports them.

Frames and units as in ``laws.py``: world frame unless a name says otherwise, twists (linear
[m/s], angular [rad/s]), wrenches (force [N], moment [N m]).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike

from mic_controller.core.trajectory import RigidMotion
from mic_controller.core.validation import BoolArray, FloatArray, as_finite_array, parse_choice


class Law(StrEnum):
    MIC = "mic"
    OIC = "oic"
    IMPEDANCE = "impedance"

    @classmethod
    def parse(cls, name: str) -> Law:
        return parse_choice(cls, "law", name)


@dataclass(frozen=True)
class Grasp:
    """Where an end-effector holds the object, in the object's body frame.

    r_com_to_grasp_body [m]: the grasp point from the centre of mass; rotation_object_to_grasp:
    the end-effector frame's orientation relative to the object frame when grasped.
    """

    r_com_to_grasp_body: FloatArray
    rotation_object_to_grasp: FloatArray

    @classmethod
    def create(
        cls, r_com_to_grasp_body: ArrayLike, rotation_object_to_grasp: ArrayLike | None = None
    ) -> Grasp:
        r = as_finite_array("r_com_to_grasp_body", r_com_to_grasp_body, (3,))
        R = (
            np.eye(3)
            if rotation_object_to_grasp is None
            else as_finite_array("rotation_object_to_grasp", rotation_object_to_grasp, (3, 3))
        )
        return cls(r, R)


@dataclass(frozen=True)
class SqueezeSetpoint:
    """Internal force setpoint: squeeze force [N] (> 0 compresses) between grasp pairs (Eq. 11)."""

    pairs: tuple[tuple[int, int], ...] = ()
    forces: tuple[float, ...] = ()


@dataclass(frozen=True)
class ObjectState:
    """Measured object: centre-of-mass position [m], rotation (world from body), twist (6)."""

    position: FloatArray
    rotation: FloatArray
    twist: FloatArray


@dataclass(frozen=True)
class ArmState:
    """Measured arm: joints (command order) and the wrist sensor's wrench.

    ``wrench_on_object`` [N, N m]: the wrench this end-effector applies on the object, at its
    grasp point, world frame.
    """

    q: FloatArray
    qdot: FloatArray
    wrench_on_object: FloatArray


@dataclass(frozen=True)
class ControllerInput:
    """One tick's measurements and references. ``t`` [s] is the sensor time."""

    t: float
    object: ObjectState
    arms: Sequence[ArmState]
    desired: RigidMotion
    contact_wrench_exact: FloatArray | None = None


@dataclass
class Diagnostics:
    """What a tick computed, for /mic/state. Arrays per arm are stacked along axis 0."""

    object_error: FloatArray
    object_error_rate: FloatArray
    object_accel_commanded: FloatArray
    contact_wrench_estimated: FloatArray
    object_wrench_required: FloatArray
    ee_wrench_required: FloatArray
    ee_wrench_internal: FloatArray
    ee_error: FloatArray
    ee_error_rate: FloatArray
    jacobian_damping: FloatArray
    grasp_condition_number: float
    grasp_regularization: float

    @property
    def grasp_regularized(self) -> bool:
        return self.grasp_regularization > 0.0

    @property
    def jacobian_damped(self) -> bool:
        return any(damping > 0.0 for damping in self.jacobian_damping.tolist())


@dataclass
class ControlOutput:
    """Joint efforts per arm (after saturation), what the law asked for, and which joints clipped."""

    efforts: list[FloatArray]
    efforts_unsaturated: list[FloatArray]
    saturated: list[BoolArray]
    diagnostics: Diagnostics

    @property
    def any_saturated(self) -> bool:
        return any(bool(s.any()) for s in self.saturated)
