"""Desired motions and the grasp constraint of Eq. 16, checked by finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from mic_controller.core.spatial import rotation_from_vector, rotation_vector
from mic_controller.core.trajectory import (
    ExponentialApproach,
    HeldPose,
    MinimumJerk,
    Piecewise,
    RigidMotion,
    Trajectory,
    grasp_point_motion,
)

R_GOAL = rotation_from_vector([0.3, -0.5, 0.8])


def finite_difference_twist(traj: Trajectory, t: float, h: float = 1e-6) -> np.ndarray:
    a, b = traj.sample(t - h), traj.sample(t + h)
    return np.concatenate(
        [(b.position - a.position) / (2 * h), rotation_vector(b.rotation @ a.rotation.T) / (2 * h)]
    )


def finite_difference_accel(traj: Trajectory, t: float, h: float = 1e-5) -> np.ndarray:
    return (traj.sample(t + h).twist - traj.sample(t - h).twist) / (2 * h)


TRAJECTORIES: dict[str, Trajectory] = {
    "exponential": ExponentialApproach([0, 0, 0], [1, 0.5, 0], 0.7, goal_rotation=R_GOAL),
    "minimum_jerk": MinimumJerk([0.1, 0, 0.6], [0.4, 0.2, 0.5], 2.0, goal_rotation=R_GOAL, t0=0.5),
}


@pytest.mark.parametrize("name", list(TRAJECTORIES))
@pytest.mark.parametrize("t", [0.6, 1.3, 2.2])
def test_trajectory_twist_and_acceleration_are_the_derivatives_of_its_pose(
    name: str, t: float
) -> None:
    traj = TRAJECTORIES[name]
    np.testing.assert_allclose(traj.sample(t).twist, finite_difference_twist(traj, t), atol=1e-7)
    np.testing.assert_allclose(traj.sample(t).accel, finite_difference_accel(traj, t), atol=1e-5)


def test_the_paper_trajectory_is_one_minus_exp_minus_t() -> None:
    traj = ExponentialApproach([0, 0, 0], [1, 0, 0], 1.0)
    for t in (0.0, 0.5, 2.0, 7.0):
        s = traj.sample(t)
        assert s.position[0] == pytest.approx(1 - np.exp(-t))
        assert s.twist[0] == pytest.approx(np.exp(-t))
        assert s.accel[0] == pytest.approx(-np.exp(-t))


def test_minimum_jerk_starts_and_ends_at_rest_on_its_poses() -> None:
    traj = MinimumJerk([0, 0, 0], [1, 2, 3], 2.0, goal_rotation=R_GOAL, t0=1.0)
    for t, position, rotation in ((1.0, [0, 0, 0], np.eye(3)), (3.0, [1, 2, 3], R_GOAL)):
        s = traj.sample(t)
        np.testing.assert_allclose(s.position, position, atol=1e-12)
        np.testing.assert_allclose(s.rotation, rotation, atol=1e-12)
        np.testing.assert_allclose(s.twist, 0.0, atol=1e-12)
        np.testing.assert_allclose(s.accel, 0.0, atol=1e-12)
    assert traj.sample(2.0).position == pytest.approx([0.5, 1.0, 1.5])


def test_a_held_pose_does_not_move_and_a_piecewise_trajectory_switches_on_time() -> None:
    hold = HeldPose([1, 2, 3])
    s = hold.sample(100.0)
    np.testing.assert_allclose(s.twist, 0.0)
    move = MinimumJerk([0, 0, 0], [1, 2, 3], 1.0)
    plan = Piecewise([(0.0, move), (1.0, hold)])
    np.testing.assert_allclose(plan.sample(0.5).position, move.sample(0.5).position)
    np.testing.assert_allclose(plan.sample(1.5).position, [1, 2, 3])
    with pytest.raises(ValueError, match="start times must increase"):
        Piecewise([(1.0, move), (0.5, hold)])


def test_the_grasp_constraint_gives_the_end_effector_motion_of_a_rigidly_attached_point() -> None:
    traj = TRAJECTORIES["minimum_jerk"]
    r_body = np.array([0.15, -0.05, 0.02])
    R_og = rotation_from_vector([0.0, np.pi / 2, 0.0])

    class GraspPoint:
        def sample(self, t: float) -> RigidMotion:
            return grasp_point_motion(traj.sample(t), r_body, R_og)

    point = GraspPoint()
    for t in (0.8, 1.5):
        s = point.sample(t)
        obj = traj.sample(t)
        np.testing.assert_allclose(s.position, obj.position + obj.rotation @ r_body)
        np.testing.assert_allclose(s.rotation, obj.rotation @ R_og)
        np.testing.assert_allclose(s.twist, finite_difference_twist(point, t), atol=1e-7)
        np.testing.assert_allclose(s.accel, finite_difference_accel(point, t), atol=1e-5)


def test_bad_trajectory_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="time_constant must be finite and > 0"):
        ExponentialApproach([0, 0, 0], [1, 0, 0], 0.0)
    with pytest.raises(ValueError, match="duration must be finite and > 0"):
        MinimumJerk([0, 0, 0], [1, 0, 0], -1.0)
    with pytest.raises(ValueError, match="goal_position must be finite"):
        MinimumJerk([0, 0, 0], [np.nan, 0, 0], 1.0)
