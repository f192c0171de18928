"""A wrist F/T sensor in its own frame (core.ft_sensor): the reading model against the tool's
Newton-Euler balance, the mapping back to the paper's convention (a known wrench at the grasp
to the sensor and back, the tool's gravity removed at any q), the sensor frame in the arm's
model against PyBullet's, the motion by differences, and the least-squares calibration."""

from __future__ import annotations

import os

import numpy as np
import pybullet as pb
import pybullet_data
import pytest

from mic_controller.core.arm_model import ArmModel
from mic_controller.core.ft_sensor import (
    MotionDifference,
    Tool,
    ToolMotion,
    WristSensor,
    estimate_tool_and_bias,
    sensor_reading,
    wrench_on_object,
)
from mic_controller.core.spatial import rotation_from_vector

IIWA = os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf")
EE = "lbr_iiwa_link_7"
G = np.array([0.0, 0.0, -9.81])
TOOL = Tool.create(0.8, [0.005, 0.01, 0.03], np.diag([0.002, 0.003, 0.001]))
SENSOR_POSITION = np.array([0.01, -0.02, -0.06])  # in link 7's frame
SENSOR_ROTATION = rotation_from_vector([0.3, -0.2, 0.5])
BIAS = np.array([1.5, -0.7, 2.0, 0.05, -0.02, 0.03])


def random_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return rotation_from_vector(rng.normal(size=3)), rng.normal(size=3), rng.normal(size=3)


def test_the_reading_is_the_tools_newton_euler_balance() -> None:
    """Every wrench on the tool -- the flange's (minus the reading), the object's (minus the
    wrench on it, at the end-effector point), its weight -- sums to its rate of momentum
    (m a_c; I al + w x I w about its centre of mass)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        R, o, e = random_pose(rng)
        w = rng.normal(size=6) * 10
        motion = ToolMotion(rng.normal(size=3), rng.normal(size=3), rng.normal(size=3))
        s = sensor_reading(R, o, e, w, TOOL, G, motion)
        flange_f, flange_n = -(R @ s[:3]), -(R @ s[3:])  # on the tool, about o
        c = o + R @ TOOL.com
        force = flange_f - w[:3] + TOOL.mass * G
        moment = (
            flange_n
            + np.cross(o - c, flange_f)
            - w[3:]
            + np.cross(e - c, -w[:3])  # the object's push, at e; gravity acts at c
        )
        inertia = R @ TOOL.inertia @ R.T
        wv = motion.angular_velocity
        np.testing.assert_allclose(force, TOOL.mass * motion.com_acceleration, atol=1e-12)
        np.testing.assert_allclose(
            moment, inertia @ motion.angular_acceleration + np.cross(wv, inertia @ wv), atol=1e-12
        )


def test_a_tool_hanging_free_reads_its_weight_in_the_sensor_frame() -> None:
    R = rotation_from_vector([0.0, np.pi / 2, 0.0])  # sensor x axis pointing down
    s = sensor_reading(R, np.zeros(3), np.ones(3), np.zeros(6), TOOL, G)
    weight = R.T @ (TOOL.mass * G)
    np.testing.assert_allclose(s[:3], weight, atol=1e-12)
    np.testing.assert_allclose(s[:3], [TOOL.mass * 9.81, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s[3:], np.cross(TOOL.com, weight), atol=1e-12)


def test_a_known_wrench_goes_to_the_sensor_and_back() -> None:
    rng = np.random.default_rng(2)
    for motion in (None, ToolMotion(rng.normal(size=3), rng.normal(size=3), rng.normal(size=3))):
        for _ in range(10):
            R, o, e = random_pose(rng)
            w = rng.normal(size=6) * 20
            s = sensor_reading(R, o, e, w, TOOL, G, motion)
            np.testing.assert_allclose(wrench_on_object(R, o, e, s, TOOL, G, motion), w, atol=1e-11)


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    model = ArmModel(IIWA, EE, base_position=[-0.75, 0.0, 0.0])
    model.add_frame("left_ft", EE, SENSOR_POSITION, SENSOR_ROTATION)
    return model


def test_the_sensor_frame_in_the_model_is_pybullets_link_frame_with_the_offset(
    arm: ArmModel,
) -> None:
    """The frame mic_node adds to its model is where the simulator puts the sensor (to
    PyBullet's rounding of the URDF's angles, ~2e-7)."""
    client = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(IIWA, [-0.75, 0.0, 0.0], useFixedBase=True, physicsClientId=client)
        rng = np.random.default_rng(3)
        for _ in range(5):
            q = rng.uniform(-1.5, 1.5, 7)
            for j in range(7):
                pb.resetJointState(body, j, q[j], physicsClientId=client)
            state = pb.getLinkState(body, 6, computeForwardKinematics=1, physicsClientId=client)
            R_link = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            ((o, R, _),) = arm.frame_states(["left_ft"], q, np.zeros(7))
            np.testing.assert_allclose(o, np.array(state[4]) + R_link @ SENSOR_POSITION, atol=1e-6)
            np.testing.assert_allclose(R, R_link @ SENSOR_ROTATION, atol=1e-6)
    finally:
        pb.disconnect(client)


def test_at_any_q_the_controller_maps_the_reading_back_with_the_tools_gravity_removed(
    arm: ArmModel,
) -> None:
    sensor = WristSensor(arm, "left_ft", TOOL, BIAS, G)
    rng = np.random.default_rng(4)
    for _ in range(10):
        q, qdot = rng.uniform(-2.0, 2.0, 7), rng.normal(size=7)
        (o, R, _), (e, _, _) = arm.frame_states(["left_ft", arm.ee_frame_name], q, qdot)
        w = rng.normal(size=6) * 20
        reading = sensor_reading(R, o, e, w, TOOL, G) + BIAS
        np.testing.assert_allclose(sensor.to_object(reading, q, qdot, 0.0), w, atol=1e-10)
        # the tool alone (nothing grasped): nothing on the object
        alone = sensor_reading(R, o, e, np.zeros(6), TOOL, G) + BIAS
        np.testing.assert_allclose(sensor.to_object(alone, q, qdot, 0.0), 0.0, atol=1e-10)


def test_the_inertial_wrench_is_removed_from_the_models_twist_by_differences(
    arm: ArmModel,
) -> None:
    """remove_inertia: the tool's motion from J_S q' at consecutive joint samples. A reading
    made with the same difference of the true twist (as the simulator makes it) maps back
    exactly; without remove_inertia the tool's m a_c is left in the force."""
    sensor = WristSensor(arm, "left_ft", TOOL, np.zeros(6), G, remove_inertia=True)
    truth = MotionDifference(TOOL)
    dt, qdot = 1e-3, np.array([0.5, -0.3, 0.4, 0.6, -0.5, 0.8, 1.0])
    q0 = np.array([0.2, 0.5, -0.1, -1.4, 0.3, 0.7, 0.0])
    w = np.array([3.0, -2.0, 10.0, 0.2, 0.1, -0.3])
    for k in range(5):
        q = q0 + k * dt * qdot
        (o, R, twist), (e, _, _) = arm.frame_states(["left_ft", arm.ee_frame_name], q, qdot)
        motion = truth(R, twist, k * dt)
        reading = sensor_reading(R, o, e, w, TOOL, G, motion)
        np.testing.assert_allclose(sensor.to_object(reading, q, qdot, k * dt), w, atol=1e-9)
    # Without it, the tool's inertial wrench stays in: m a_c on the force, here ~ 0.3 N.
    gravity_only = WristSensor(arm, "left_ft", TOOL, np.zeros(6), G)
    error = gravity_only.to_object(reading, q, qdot, k * dt)[:3] - w[:3]
    np.testing.assert_allclose(error, TOOL.mass * motion.com_acceleration, atol=1e-9)
    assert np.linalg.norm(error) > 0.1


def test_the_motion_difference_is_the_mean_acceleration_and_repeats_at_one_time() -> None:
    diff = MotionDifference(Tool.create(1.0, [0.0, 0.0, 0.0]))
    R = np.eye(3)
    first = diff(R, np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.5]), 0.0)
    assert not first.com_acceleration.any() and not first.angular_acceleration.any()
    motion = diff(R, np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.7]), 0.01)
    np.testing.assert_allclose(motion.com_acceleration, [20.0, 0.0, 0.0])
    np.testing.assert_allclose(motion.angular_acceleration, [0.0, 0.0, 20.0])
    assert diff(R, np.array([9.0, 9.0, 9.0, 9.0, 9.0, 9.0]), 0.01) is motion
    back = diff(R, np.zeros(6), 0.0)  # time went back (a restart): no acceleration
    assert not back.com_acceleration.any()


def test_the_least_squares_calibration_finds_the_tool_and_the_bias() -> None:
    """The documented procedure: the tool hanging free, at rest, in several orientations."""
    rng = np.random.default_rng(5)
    rotations = [rotation_from_vector(rng.normal(size=3) * 2) for _ in range(12)]
    readings = [
        sensor_reading(R, np.zeros(3), np.zeros(3), np.zeros(6), TOOL, G)
        + BIAS
        + rng.normal(size=6) * np.array([0.05, 0.05, 0.05, 0.002, 0.002, 0.002])
        for R in rotations
    ]
    cal = estimate_tool_and_bias(rotations, readings, G)
    assert cal.mass == pytest.approx(TOOL.mass, abs=0.02)
    np.testing.assert_allclose(cal.com, TOOL.com, atol=2e-3)
    np.testing.assert_allclose(cal.bias[:3], BIAS[:3], atol=0.08)
    np.testing.assert_allclose(cal.bias[3:], BIAS[3:], atol=0.004)
    assert cal.residual_rms[0] < 0.1 and cal.residual_rms[1] < 0.005
    with pytest.raises(ValueError, match="span 3-D"):  # one axis tilted about only: too few
        estimate_tool_and_bias([np.eye(3)] * 4, readings[:4], G)


def test_adding_a_frame_leaves_the_terms_bit_for_bit() -> None:
    plain = ArmModel(IIWA, EE, ee_offset_position=[0.0, 0.0, 0.05])
    with_sensor = ArmModel(IIWA, EE, ee_offset_position=[0.0, 0.0, 0.05])
    with_sensor.add_frame("ft", EE, SENSOR_POSITION, SENSOR_ROTATION)
    q, qdot = np.array([0.3, 0.8, -0.2, -1.2, 0.4, 0.9, 0.1]), np.linspace(-1, 1, 7)
    with_sensor.frame_states(["ft"], q + 0.1, qdot)  # its own scratch: compute is not affected
    a, b = plain.compute(q, qdot), with_sensor.compute(q, qdot)
    for name in ("position", "rotation", "jacobian", "jdot_qdot", "task_inertia", "task_bias"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    with pytest.raises(ValueError, match="already a frame"):
        with_sensor.add_frame("ft", EE)
    with pytest.raises(ValueError, match="'no_link' is not a frame"):
        with_sensor.add_frame("ft2", "no_link")
