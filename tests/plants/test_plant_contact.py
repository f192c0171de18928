"""The dual-arm plant's wall contact (ROS-free): the penalty wrench on the box's corners
against the per-corner sum written out, for poses and twists that touch the wall."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mic_sim_bridge import plant_kernel
from mic_sim_bridge.plants import MultibodyPlant


@pytest.fixture(scope="module")
def plant(dual_arm_plant: MultibodyPlant) -> MultibodyPlant:
    return dual_arm_plant


def per_corner_sum(
    plant: MultibodyPlant, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray
) -> np.ndarray:
    """Each touching corner i: f_i = max(0, k/4 depth_i + c/4 rate_i) n at r_i, with
    rate_i = -(v + w x r_i) . n; the wrench about the centre of mass, summed corner by corner."""
    wall = plant.scenario.obstacle
    assert wall is not None
    wrench = np.zeros(6)
    for corner in plant._corners:
        r = rotation @ corner
        depth = float((wall.position - position - r) @ wall.normal)
        if depth <= 0.0:
            continue
        rate = -float((twist[:3] + np.cross(twist[3:], r)) @ wall.normal)
        f = max(0.0, 0.25 * (wall.stiffness * depth + wall.damping * rate)) * wall.normal
        wrench[:3] += f
        wrench[3:] += np.cross(r, f)
    return wrench


def test_the_penalty_wrench_is_the_sum_over_the_touching_corners(plant: MultibodyPlant) -> None:
    wall = plant.scenario.obstacle
    assert wall is not None
    rng = np.random.default_rng(4)
    start = plant._object_state()[0]
    # Moving the centre by s n changes every corner's depth by -s: at s = the deepest corner's
    # depth (unrotated), that corner just touches; beyond it (s smaller) it is in the wall.
    gap = float(np.max((wall.position - start - plant._corners) @ wall.normal))
    touched = 0
    for _ in range(200):
        rotation = Rotation.from_rotvec(rng.normal(0.0, 0.2, 3)).as_matrix()
        position = start + (gap + rng.uniform(-0.02, 0.01)) * wall.normal
        position = position + rng.normal(0.0, 0.01, 3)
        twist = rng.normal(0.0, 0.5, 6)
        expected = per_corner_sum(plant, position, rotation, twist)
        got = np.zeros(6)  # plant_kernel.penalty_wrench, which the plant's physics step evaluates
        plant_kernel.penalty_wrench(
            position, np.ascontiguousarray(rotation), twist, plant._corners, plant._wall_row, got
        )
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
        touched += bool(np.any(expected))
    assert 50 < touched < 200  # both sides of the wall were tried
