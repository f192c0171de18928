"""quaternion_from_rotation: Shepperd's method against Pinocchio, and no memory growth.

The nodes convert a rotation to a quaternion every tick; the Pinocchio constructor it
replaced leaked ~70 B a call (+93 MB in mic_node over a 10-minute soak)."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pytest

from mic_controller.core.spatial import (
    quaternion_from_rotation,
    rotation_from_quaternion,
    rotation_from_vector,
)


def rotations() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    out = [rotation_from_vector(rng.normal(size=3) * rng.uniform(0.0, np.pi)) for _ in range(500)]
    # Each branch of the method, and half turns (w = 0) about each axis.
    out += [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]
    out += [np.diag([-1.0, -1.0, 1.0]), rotation_from_vector([0.0, 0.0, np.pi - 1e-9])]
    return out


@pytest.mark.parametrize("rotation", rotations())
def test_it_agrees_with_pinocchio_and_round_trips(rotation: np.ndarray) -> None:
    q = quaternion_from_rotation(rotation)
    ref = pin.Quaternion(rotation)
    expected = np.array([ref.x, ref.y, ref.z, ref.w])
    expected = expected if expected[3] >= 0.0 else -expected
    assert q[3] >= 0.0 and np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    if abs(expected[3]) > 1e-12:
        np.testing.assert_allclose(q, expected, atol=1e-14)
    np.testing.assert_allclose(rotation_from_quaternion(q), rotation, atol=1e-14)


def resident_kib() -> int:
    status = open(f"/proc/{os.getpid()}/status").read()  # noqa: SIM115
    return int(status.split("VmRSS:")[1].split()[0])


def test_a_hundred_thousand_calls_do_not_grow_the_process() -> None:
    rotation = rotation_from_vector([0.1, -0.2, 0.3])
    quaternion_from_rotation(rotation)
    before = resident_kib()
    for _ in range(100_000):
        quaternion_from_rotation(rotation)
    assert resident_kib() - before < 2048  # the leaking version grew ~7 MB here
