"""What rosbag2's MCAP storage (ROS 2 Jazzy, bag metadata version 9) writes around the messages.

No rclpy here: the recorder turns rclpy's objects into the plain values below.

- Schema data: the full concatenated ``.msg`` definition of a type, as rosbag2 builds it:
  :func:`mic_controller.wire.msgdef.message_definition` (re-exported here with its error
  and separator), which the controller's wire images read too.
- Channel metadata: ``offered_qos_profiles`` (YAML list of the publishers' QoS) and
  ``topic_type_hash`` (``RIHS01_...``).
- The ``rosbag2`` Metadata record: ``serialized_metadata`` = the bag metadata YAML.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import yaml

from mic_controller.wire.msgdef import (
    DEFINITION_SEPARATOR,
    DefinitionNotFoundError,
    message_definition,
)

__all__ = [
    "BAG_METADATA_VERSION",
    "DEFINITION_SEPARATOR",
    "INFINITE_NS",
    "ROS_DISTRO",
    "DefinitionNotFoundError",
    "OfferedQos",
    "TopicSummary",
    "bag_metadata_yaml",
    "message_definition",
    "qos_profiles_yaml",
]

BAG_METADATA_VERSION = 9  # Jazzy
ROS_DISTRO = os.environ.get("ROS_DISTRO") or "jazzy"
INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE {9223372036 s, 854775807 ns}


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's offered QoS, as rosbag2 stores it (policies by their rmw names)."""

    history: str = "unknown"  # keep_last, keep_all, system_default, unknown
    depth: int = 0
    reliability: str = "reliable"  # reliable, best_effort, ...
    durability: str = "volatile"  # volatile, transient_local, ...
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def as_yaml_data(self) -> dict[str, object]:
        """The mapping rosbag2 writes for this profile (durations as sec/nsec)."""

        def duration(ns: int) -> dict[str, int]:
            return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": duration(self.deadline_ns),
            "lifespan": duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }


def qos_profiles_yaml(profiles: Sequence[OfferedQos]) -> str:
    """The ``offered_qos_profiles`` channel metadata: a YAML list ("" when there is none)."""
    if not profiles:
        return ""
    return yaml.safe_dump([p.as_yaml_data() for p in profiles], sort_keys=False)


@dataclass(frozen=True)
class TopicSummary:
    """A recorded topic as the bag metadata lists it."""

    name: str
    type: str
    type_hash: str
    offered_qos: tuple[OfferedQos, ...]
    message_count: int


def bag_metadata_yaml(
    file_name: str,
    topics: Sequence[TopicSummary],
    start_ns: int,
    end_ns: int,
    custom_data: dict[str, str] | None = None,
) -> str:
    """The YAML rosbag2 puts under ``serialized_metadata`` in its ``rosbag2`` Metadata record."""
    count = sum(t.message_count for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    data = {
        "version": BAG_METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": [q.as_yaml_data() for q in t.offered_qos],
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ROS_DISTRO,
    }
    return yaml.safe_dump(data, sort_keys=False)
