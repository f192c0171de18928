"""Task-space dynamics of one arm through Pinocchio (paper Eq. 1-2).

    H~(q) x~'' + C~(q, q') = Q~,   x~' = J q',   tau = J^T Q~

with the task-space inertia H~ = (J H^-1 J^T)^-1 and bias C~ = H~ (J H^-1 h - J' q'), where
H is the joint mass matrix and h = C(q, q') q' + g(q) the joint bias. J is the end-effector
frame's Jacobian with world-aligned axes (linear velocity of the frame origin, angular
velocity), so x~' is a world-frame twist -- no Euler angles.

An arm may control fewer than six task coordinates (the paper's 1-DOF arm controls one):
``task_axes`` selects the rows of the world-frame twist it acts on. Near a singularity the
inverse of J H^-1 J^T is damped, and the damping is reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from mic_controller.core.object_dynamics import STANDARD_GRAVITY
from mic_controller.core.validation import FloatArray, as_finite_array

# Damped inverse (see damped_inverse): below SINGULAR_RATIO for the smallest eigenvalue of
# the Jacobi-scaled J H^-1 J^T the inverse is damped, smoothly up to MAX_DAMPING_RATIO.
SINGULAR_RATIO = 1e-3
MAX_DAMPING_RATIO = 1e-2


@dataclass
class ArmTerms:
    """Everything the laws need of one arm at one instant. World frame throughout.

    position [m], rotation (world from end-effector), twist (6) = J q', jacobian (6 x nv),
    jdot_qdot (6) = J' q' (classical acceleration at zero joint acceleration),
    mass_matrix H and its inverse (nv x nv), bias h (nv) [N m], and in the selected task
    coordinates: task_jacobian (m x nv), task_inertia H~ (m x m), task_bias C~ (m), and
    the damping added to J H^-1 J^T before inversion (0 when none was needed).
    """

    q: FloatArray
    qdot: FloatArray
    position: FloatArray
    rotation: FloatArray
    twist: FloatArray
    jacobian: FloatArray
    jdot_qdot: FloatArray
    mass_matrix: FloatArray
    mass_matrix_inv: FloatArray
    bias: FloatArray
    task_jacobian: FloatArray
    task_inertia: FloatArray
    task_bias: FloatArray
    damping: float


class ArmModel:
    """One arm: a Pinocchio model of a URDF, its end-effector frame and its base placement.

    Parameters
    ----------
    urdf_path: the robot description.
    ee_frame: name of the end-effector frame (a link or joint of the URDF).
    joint_names: the arm's joints in command order (default: the URDF's order). Each must be
        a one-DOF joint (revolute or prismatic).
    base_position, base_rotation: placement of the URDF's root in the world [m].
    gravity_world: [m/s^2].
    task_axes: indices (0..5) of the world-frame twist coordinates the arm controls
        (default all six).
    posture_stiffness, posture_damping: joint-space posture gains [N m/rad], [N m s/rad]
        for the null space of redundant arms; ``rest_q`` is the posture.
    """

    def __init__(
        self,
        urdf_path: str | Path,
        ee_frame: str,
        joint_names: Sequence[str] | None = None,
        base_position: ArrayLike | None = None,
        base_rotation: ArrayLike | None = None,
        gravity_world: ArrayLike = STANDARD_GRAVITY,
        task_axes: Sequence[int] | None = None,
        rest_q: ArrayLike | None = None,
        posture_stiffness: float = 0.0,
        posture_damping: float = 0.0,
    ) -> None:
        path = Path(urdf_path)
        if not path.is_file():
            raise ValueError(f"urdf_path: no such file {str(path)!r}")
        try:
            self.model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"urdf_path: Pinocchio cannot load {str(path)!r}: {exc}") from exc
        model = self.model
        if model.nq != model.nv:
            raise ValueError(
                f"urdf_path: {path.name} has joints with more than one configuration "
                "coordinate (continuous or floating joints are not supported)"
            )
        urdf_joints = [str(n) for n in list(model.names)[1:]]
        names = list(urdf_joints if joint_names is None else joint_names)
        unknown = [n for n in names if n not in urdf_joints]
        if unknown:
            raise ValueError(f"joint_names: {unknown} not in {path.name} (it has {urdf_joints})")
        if sorted(names) != sorted(urdf_joints):
            raise ValueError(
                f"joint_names must list every moving joint of {path.name} once: "
                f"got {names}, the URDF has {urdf_joints}"
            )
        self.joint_names = names
        # command order -> Pinocchio's q/v index
        self._index = np.array([model.joints[model.getJointId(n)].idx_v for n in names])
        if not model.existFrame(ee_frame):
            frames = [str(f.name) for f in model.frames]
            raise ValueError(
                f"ee_frame: {ee_frame!r} is not a frame of {path.name} (frames: {frames})"
            )
        self.ee_frame = ee_frame
        self._frame_id = model.getFrameId(ee_frame)
        self.base_position = (
            np.zeros(3)
            if base_position is None
            else as_finite_array("base_position", base_position, (3,))
        )
        self.base_rotation = (
            np.eye(3)
            if base_rotation is None
            else as_finite_array("base_rotation", base_rotation, (3, 3))
        )
        if not np.allclose(self.base_rotation @ self.base_rotation.T, np.eye(3), atol=1e-6):
            raise ValueError("base_rotation must be a rotation matrix")
        gravity = as_finite_array("gravity_world", gravity_world, (3,))
        model.gravity.linear = self.base_rotation.T @ gravity
        axes = list(range(6)) if task_axes is None else [int(a) for a in task_axes]
        if not axes or any(a < 0 or a > 5 for a in axes) or len(set(axes)) != len(axes):
            raise ValueError(
                f"task_axes must be distinct indices in 0..5, got {list(task_axes or [])}"
            )
        self.task_axes = np.array(axes)
        self.nv = model.nv
        self.effort_limits = np.asarray(model.effortLimit, dtype=np.float64)[self._index].copy()
        self.position_lower = np.asarray(model.lowerPositionLimit, dtype=np.float64)[
            self._index
        ].copy()
        self.position_upper = np.asarray(model.upperPositionLimit, dtype=np.float64)[
            self._index
        ].copy()
        self.rest_q = (
            np.zeros(self.nv) if rest_q is None else as_finite_array("rest_q", rest_q, (self.nv,))
        )
        self.posture_stiffness = float(posture_stiffness)
        self.posture_damping = float(posture_damping)
        self.data = model.createData()
        self._rot6 = np.zeros((6, 6))
        self._rot6[:3, :3] = self.base_rotation
        self._rot6[3:, 3:] = self.base_rotation
        self._q = np.zeros(model.nq)
        self._v = np.zeros(model.nv)
        self._zero = np.zeros(model.nv)

    @property
    def n_task(self) -> int:
        return len(self.task_axes)

    def _to_pinocchio(self, values: FloatArray, out: FloatArray) -> FloatArray:
        out[self._index] = values
        return out

    def compute(self, q: ArrayLike, qdot: ArrayLike) -> ArmTerms:
        """All the terms of Eq. 1-2 at joint positions ``q`` and velocities ``qdot`` (command order)."""
        q_cmd = as_finite_array("q", q, (self.nv,))
        v_cmd = as_finite_array("qdot", qdot, (self.nv,))
        model, data, fid = self.model, self.data, self._frame_id
        qp = self._to_pinocchio(q_cmd, self._q)
        vp = self._to_pinocchio(v_cmd, self._v)
        idx = self._index
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        # J' q': classical acceleration of the frame with zero joint acceleration.
        pin.forwardKinematics(model, data, qp, vp, self._zero)
        pin.updateFramePlacement(model, data, fid)
        jdot_qdot = self._rot6 @ pin.getFrameClassicalAcceleration(model, data, fid, world).vector
        placement = data.oMf[fid]
        position = self.base_position + self.base_rotation @ placement.translation
        rotation = self.base_rotation @ placement.rotation
        pin.computeJointJacobians(model, data, qp)
        frame_jacobian = pin.getFrameJacobian(model, data, fid, world).reshape(6, model.nv)
        jacobian = (self._rot6 @ frame_jacobian)[:, idx]
        nv = model.nv
        H = pin.crba(model, data, qp).reshape(nv, nv)[np.ix_(idx, idx)]
        H_inv = pin.computeMinverse(model, data, qp).reshape(nv, nv)[np.ix_(idx, idx)]
        h = np.asarray(pin.nonLinearEffects(model, data, qp, vp)).reshape(nv)[idx]
        J_t = jacobian[self.task_axes]
        A = J_t @ H_inv @ J_t.T
        task_inertia, damping = damped_inverse(A)
        task_bias = task_inertia @ (J_t @ (H_inv @ h) - jdot_qdot[self.task_axes])
        return ArmTerms(
            q=q_cmd,
            qdot=v_cmd,
            position=position,
            rotation=rotation,
            twist=jacobian @ v_cmd,
            jacobian=jacobian,
            jdot_qdot=jdot_qdot,
            mass_matrix=H,
            mass_matrix_inv=H_inv,
            bias=h,
            task_jacobian=J_t,
            task_inertia=task_inertia,
            task_bias=task_bias,
            damping=damping,
        )

    def joint_efforts(self, terms: ArmTerms, task_wrench_world: FloatArray) -> FloatArray:
        """tau = J^T Q~ plus, for a redundant arm, a posture torque in the dynamically
        consistent null space: (1 - J^T Jbar^T) tau_0, Jbar = H^-1 J^T H~,
        tau_0 = -k (q - q_rest) - d q'. ``task_wrench_world`` is the full 6-vector Q~;
        only the arm's task axes act."""
        J_t = terms.task_jacobian
        tau = J_t.T @ task_wrench_world[self.task_axes]
        if self.nv > self.n_task and (self.posture_stiffness > 0.0 or self.posture_damping > 0.0):
            tau0 = (
                -self.posture_stiffness * (terms.q - self.rest_q)
                - self.posture_damping * terms.qdot
            )
            J_bar = terms.mass_matrix_inv @ J_t.T @ terms.task_inertia
            tau = tau + tau0 - J_t.T @ (J_bar.T @ tau0)
        return np.asarray(tau, dtype=np.float64)

    def gravity_torque(self, q: ArrayLike) -> FloatArray:
        """g(q) [N m], command order."""
        qp = self._to_pinocchio(as_finite_array("q", q, (self.nv,)), self._q)
        gravity = np.asarray(pin.computeGeneralizedGravity(self.model, self.data, qp), np.float64)
        return np.array(gravity[self._index], dtype=np.float64)


def damped_inverse(A: FloatArray) -> tuple[FloatArray, float]:
    """Inverse of the symmetric positive-semidefinite J H^-1 J^T, damped near singularity.

    The eigenvalues of J H^-1 J^T mix units (1/kg and 1/(kg m^2)), so singularity is judged
    on the Jacobi-scaled matrix S = D^-1/2 A D^-1/2, D = diag(A), whose eigenvalues s are
    dimensionless (they sum to m). With S = U diag(s) U^T the inverse is
    D^-1/2 U diag(s / (s^2 + l^2)) U^T D^-1/2, where l^2 = (1 - (s_min / SINGULAR_RATIO)^2)
    MAX_DAMPING_RATIO^2 when s_min < SINGULAR_RATIO, else 0 (the plain inverse).
    Returns (inverse, l^2); l^2 = 0 means no damping.
    """
    diag = np.diag(A).copy()
    if not np.all(np.isfinite(A)) or diag.max() <= 0.0:
        raise ValueError(
            f"J H^-1 J^T must be finite, positive semidefinite and non-zero, got diagonal {diag}"
        )
    # A task direction the arm cannot move at all has a zero diagonal: scale it like the rest.
    diag = np.maximum(diag, 1e-12 * diag.max())
    scale = 1.0 / np.sqrt(diag)
    S = A * np.outer(scale, scale)
    s, U = np.linalg.eigh(S)
    s_min = float(s[0])
    if s_min >= SINGULAR_RATIO:
        inverse_scaled = (U / s) @ U.T
        lam2 = 0.0
    else:
        lam2 = (1.0 - (max(s_min, 0.0) / SINGULAR_RATIO) ** 2) * MAX_DAMPING_RATIO**2
        inverse_scaled = (U * (s / (s * s + lam2))) @ U.T
    return np.asarray(inverse_scaled * np.outer(scale, scale), dtype=np.float64), lam2
