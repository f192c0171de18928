"""The field paths (as :mod:`.cdr` and :mod:`.image` name them) of the geometry_msgs types a
tick reads or writes, in message order: what WireImage's views span and what its
``float64_index`` takes. No ROS here: the nodes' ROS-free rules name fields with them.
"""

from __future__ import annotations


def vector3_fields(prefix: str) -> list[str]:
    """Vector3 / Point at ``prefix``: x, y, z."""
    return [f"{prefix}.{a}" for a in "xyz"]


def quaternion_fields(prefix: str) -> list[str]:
    """Quaternion at ``prefix``: x, y, z, w."""
    return [f"{prefix}.{a}" for a in "xyzw"]


def pose_fields(prefix: str) -> list[str]:
    """Pose at ``prefix``: position x, y, z, orientation x, y, z, w."""
    return vector3_fields(f"{prefix}.position") + quaternion_fields(f"{prefix}.orientation")


def wrench_fields(prefix: str) -> list[str]:
    """Wrench at ``prefix``: force x, y, z, torque x, y, z."""
    return vector3_fields(f"{prefix}.force") + vector3_fields(f"{prefix}.torque")


def twist_fields(prefix: str) -> list[str]:
    """Twist at ``prefix``: linear x, y, z, angular x, y, z."""
    return vector3_fields(f"{prefix}.linear") + vector3_fields(f"{prefix}.angular")
