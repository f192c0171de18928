"""The dual-arm plant's compliant grasp (ROS-free): the end-effector frame read from PyBullet
and the 6-DOF spring-damper wrench, against the formulas written out with np.cross and
scipy's rotation vectors, for random poses, twists and joint states."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from mic_controller.scenario import GraspSpec
from mic_sim_bridge import plant_kernel
from mic_sim_bridge.plants import MultibodyPlant


@pytest.fixture(scope="module")
def plant(dual_arm_plant: MultibodyPlant) -> MultibodyPlant:
    return dual_arm_plant


def reference_wrench(
    grasp: GraspSpec,
    obj: tuple[np.ndarray, np.ndarray, np.ndarray],
    ee: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray:
    """The grasp frame g = (p + R r_g, R R_g) moves with the object (velocity v + w x r);
    the end-effector's displacement, rotation vector and rates against it, in g's axes, times
    the per-axis stiffness and damping, back in world axes."""
    p, R, twist = obj
    ee_p, ee_R, ee_twist = ee
    r = R @ grasp.position
    g_p, g_R = p + r, R @ grasp.rotation
    g_v = twist[:3] + np.cross(twist[3:], r)
    local = np.concatenate(
        [g_R.T @ (ee_p - g_p), g_R.T @ Rotation.from_matrix(ee_R @ g_R.T).as_rotvec()]
    )
    local_rate = np.concatenate([g_R.T @ (ee_twist[:3] - g_v), g_R.T @ (ee_twist[3:] - twist[3:])])
    w = grasp.stiffness * local + grasp.damping * local_rate
    return np.concatenate([g_R @ w[:3], g_R @ w[3:]])


def kernel_wrench(
    grasp: GraspSpec,
    obj: tuple[np.ndarray, np.ndarray, np.ndarray],
    ee: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray:
    """plant_kernel.grasp_wrench, the function the plant's physics step evaluates."""
    out = np.empty(6)
    p, R, v, ee_p, ee_R, ee_v, g_p, g_R, k, d = (
        np.ascontiguousarray(a, dtype=np.float64)
        for a in (*obj, *ee, grasp.position, grasp.rotation, grasp.stiffness, grasp.damping)
    )
    plant_kernel.grasp_wrench(p, R, v, ee_p, ee_R, ee_v, g_p, g_R, k, d, out)
    return out


def test_the_grasp_wrench_is_the_spring_damper_written_out(plant: MultibodyPlant) -> None:
    rng = np.random.default_rng(7)
    for grasp in plant.scenario.grasps:
        assert not grasp.rigid
        for _ in range(200):
            R = Rotation.from_rotvec(rng.normal(0.0, 1.0, 3)).as_matrix()
            obj = (rng.normal(0.0, 0.5, 3), R, rng.normal(0.0, 1.0, 6))
            # The end-effector near its grasp frame (the spring's working range), and far.
            g_R = R @ grasp.rotation
            offset = Rotation.from_rotvec(rng.normal(0.0, rng.choice([0.05, 1.0]), 3))
            ee = (
                obj[0] + R @ grasp.position + rng.normal(0.0, 0.02, 3),
                offset.as_matrix() @ g_R,
                rng.normal(0.0, 1.0, 6),
            )
            np.testing.assert_allclose(
                kernel_wrench(grasp, obj, ee),
                reference_wrench(grasp, obj, ee),
                rtol=1e-9,
                atol=1e-9,
            )


@pytest.mark.parametrize("tool", [False, True])
def test_the_end_effector_frame_is_the_link_state_moved_to_the_tool_point(
    plant: MultibodyPlant, tool: bool
) -> None:
    """Pose: the link frame times the tool offset; velocity: the link's centre-of-mass velocity
    moved to the tool point (v + w x (p - c))."""
    rng = np.random.default_rng(11 + tool)
    client = plant._client
    for plant_arm in plant._arms:
        arm = plant_arm
        if tool:
            arm = dataclasses.replace(
                plant_arm,
                spec=dataclasses.replace(
                    arm.spec,
                    ee_offset_position=np.array([0.01, -0.02, 0.12]),
                    ee_offset_rotation=Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix(),
                ),
            )
        saved = pb.getJointStates(arm.body, arm.joints, physicsClientId=client)
        try:
            for _ in range(20):
                for j in arm.joints:
                    pb.resetJointState(
                        arm.body,
                        j,
                        rng.uniform(-1.0, 1.0),
                        rng.normal(0.0, 1.0),
                        physicsClientId=client,
                    )
                state = pb.getLinkState(
                    arm.body, arm.ee_link, computeLinkVelocity=1, physicsClientId=client
                )
                R_link = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                position = np.array(state[4]) + R_link @ arm.spec.ee_offset_position
                w = np.array(state[7])
                v = np.array(state[6]) + np.cross(w, position - np.array(state[0]))
                got = plant._ee_frame(arm)
                np.testing.assert_allclose(got[0], position, rtol=0, atol=1e-12)
                np.testing.assert_allclose(
                    got[1], R_link @ arm.spec.ee_offset_rotation, rtol=0, atol=1e-12
                )
                np.testing.assert_allclose(got[2], np.concatenate([v, w]), rtol=0, atol=1e-12)
        finally:
            for j, (q, qdot, *_) in zip(arm.joints, saved, strict=True):
                pb.resetJointState(arm.body, j, q, qdot, physicsClientId=client)
