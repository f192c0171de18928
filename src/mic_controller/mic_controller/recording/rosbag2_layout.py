"""rosbag2's bag metadata (ROS 2 Jazzy, version 9), which no library writes on its own.

rosbags' ``Writer`` builds this mapping inside its ``close()``; rosbag2's MCAP storage puts
it twice: as the ``serialized_metadata`` of a ``rosbag2`` Metadata record in the file, and,
wrapped in ``rosbag2_bagfile_information``, as ``metadata.yaml`` in the bag folder (which is
what rosbags' ``AnyReader`` and ``ros2 bag info`` open a folder by). No rclpy here.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import yaml
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import dump_qos_v9

__all__ = [
    "BAG_METADATA_FILE",
    "BAG_METADATA_RECORD",
    "BAG_METADATA_VERSION",
    "ROS_DISTRO",
    "TopicSummary",
    "bag_metadata",
    "bag_metadata_file_yaml",
    "bag_metadata_record_yaml",
]

BAG_METADATA_VERSION = 9  # Jazzy; rosbags reads up to 9
BAG_METADATA_RECORD = "rosbag2"  # the Metadata record's name; its key: serialized_metadata
BAG_METADATA_FILE = "metadata.yaml"
ROS_DISTRO = os.environ.get("ROS_DISTRO") or "jazzy"


@dataclass(frozen=True)
class TopicSummary:
    """A recorded topic as the bag metadata lists it."""

    name: str
    type: str
    type_hash: str
    offered_qos: tuple[Qos, ...]
    message_count: int


def bag_metadata(
    file_names: Sequence[str],
    topics: Sequence[TopicSummary],
    start_ns: int,
    end_ns: int,
    custom_data: dict[str, str] | None = None,
) -> dict[str, Any]:
    """The bag metadata of the storage files ``file_names`` (one, here) holding ``topics``,
    their messages logged from ``start_ns`` to ``end_ns``."""
    count = sum(t.message_count for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    return {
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
                    "offered_qos_profiles": dump_qos_v9(list(t.offered_qos)),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(file_names),
        "files": [
            {
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
            for name in file_names
        ],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ROS_DISTRO,
    }


def bag_metadata_record_yaml(metadata: dict[str, Any]) -> str:
    """The ``serialized_metadata`` of the ``rosbag2`` Metadata record."""
    return yaml.safe_dump(metadata, sort_keys=False)


def bag_metadata_file_yaml(metadata: dict[str, Any]) -> str:
    """The text of a bag folder's ``metadata.yaml``."""
    return yaml.safe_dump({"rosbag2_bagfile_information": metadata}, sort_keys=False)
