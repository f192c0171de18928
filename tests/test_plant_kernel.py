"""The compiled pieces of the dual-arm plant (mic_sim_bridge.plant_kernel) against the
libraries they replace: PyBullet's quaternion matrix, Pinocchio's SO(3) log. (The grasp
spring and the wall penalty are held to their written-out formulas in test_plant_grasp.py
and test_plant_contact.py; the plant's whole step to the numpy one in test_sim_node.py's
runs.)"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pybullet as pb
from scipy.spatial.transform import Rotation

from mic_sim_bridge import plant_kernel


def test_the_quaternion_matrix_is_pybullets_bit_for_bit_off_unit_length_too() -> None:
    rng = np.random.default_rng(3)
    out = np.empty((3, 3))
    for _ in range(500):
        q = Rotation.random(random_state=rng).as_quat()
        q *= 1.0 + rng.normal(0.0, 1e-7)  # PyBullet's quaternions are a rounding off unit
        plant_kernel.quaternion_matrix(q, out)
        expected = np.array(pb.getMatrixFromQuaternion(q.tolist())).reshape(3, 3)
        np.testing.assert_array_equal(out, expected)


def test_log3_is_pinocchios_from_tiny_angles_to_half_turns() -> None:
    rng = np.random.default_rng(5)
    out = np.empty(3)
    angles = np.concatenate(
        [
            [0.0, 1e-12, 1e-8, 1e-5, 9.9e-5, 1.01e-4, 0.3, 2.0, 3.0],
            np.pi - np.array([2e-3, 1.01e-3, 0.99e-3, 1e-4, 1e-6, 0.0]),
            rng.uniform(0.0, np.pi, 200),
        ]
    )
    for angle in angles:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = Rotation.from_rotvec(angle * axis).as_matrix()
        plant_kernel.log3(R, out)
        expected = pin.log3(R)
        np.testing.assert_allclose(pin.exp3(out), R, rtol=0.0, atol=1e-12)
        if angle < 3.0:
            np.testing.assert_allclose(out, expected, rtol=0.0, atol=1e-10)
        else:
            # Towards a half turn both lose digits (sin -> 0), and at it v and -v are the same
            # rotation: the angles agree.
            np.testing.assert_allclose(np.linalg.norm(out), np.linalg.norm(expected), atol=1e-9)


def test_substep_forces_skips_rigid_grasps_and_an_absent_wall() -> None:
    obj = np.zeros(plant_kernel.OBJECT)
    obj[6] = 1.0  # identity quaternion
    links = np.zeros((2, plant_kernel.LINK))
    links[:, 6] = 1.0
    grasps = np.zeros((2, plant_kernel.GRASP))
    for g in grasps:
        g[3:12] = np.eye(3).ravel()
        g[15:24] = np.eye(3).ravel()
        g[24:30] = 100.0
    links[1, 0] = 0.01  # arm 1's tool 1 cm off its grasp along x: a 1 N pull on the object
    forces = np.full((2, plant_kernel.FORCES), 7.0)
    contact = np.full(6, 7.0)
    corners = np.zeros((8, 3))
    plant_kernel.substep_forces(
        obj, links, grasps, np.array([False, True]), corners, np.zeros(0), forces, contact
    )
    np.testing.assert_array_equal(forces[0], 7.0)  # rigid: untouched
    np.testing.assert_allclose(forces[1, :6], [1.0, 0, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(forces[1, 12:], -forces[1, :6], atol=0.0)
    np.testing.assert_allclose(forces[1, 9:12], [0.01, 0, 0], atol=0.0)  # the tool point
    np.testing.assert_array_equal(contact, 0.0)
