"""What rosbag2's MCAP storage (ROS 2 Jazzy, bag metadata version 9) writes around the messages.

No rclpy here: the recorder turns rclpy's objects into the plain values below.

- Schema data: the full concatenated ``.msg`` definition of a type, built like rosbag2's
  ``LocalMessageDefinitionSource``: the type's ``.msg`` text, then for every dependency
  (depth first, each once, in sorted order per level) a line of 80 ``=``, ``MSG: pkg/Type``
  and that type's text. Falls back to the ``.idl`` files (encoding ``ros2idl``).
- Channel metadata: ``offered_qos_profiles`` (YAML list of the publishers' QoS) and
  ``topic_type_hash`` (``RIHS01_...``).
- The ``rosbag2`` Metadata record: ``serialized_metadata`` = the bag metadata YAML.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

BAG_METADATA_VERSION = 9  # Jazzy
ROS_DISTRO = os.environ.get("ROS_DISTRO") or "jazzy"
DEFINITION_SEPARATOR = "=" * 80
INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE {9223372036 s, 854775807 ns}

_PRIMITIVES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
    ]
)
# Field types in a .msg ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), as rosbag2 matches them.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")
_TYPE_NAME = re.compile(
    r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?([a-zA-Z][a-zA-Z0-9_]*)$"
)


class DefinitionNotFoundError(LookupError):
    """No .msg/.idl file for a type in the ament index."""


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


# --- message definitions ----------------------------------------------------------------
def _split_type(type_name: str) -> tuple[str, str, str]:
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise DefinitionNotFoundError(f"type name not understood: {type_name!r}")
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def _share_directory(package: str) -> Path:
    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise DefinitionNotFoundError(f"package {package!r} is not in the ament index") from None


def _load(type_name: str, extension: str) -> str:
    package, namespace, name = _split_type(type_name)
    path = _share_directory(package) / namespace / f"{name}{extension}"
    try:
        return path.read_text()
    except OSError:
        raise DefinitionNotFoundError(f"no {path}") from None


def _dependencies(text: str, package: str, extension: str) -> list[str]:
    if extension == ".idl":
        return sorted(set(_IDL_INCLUDE.findall(text)))
    deps: set[str] = set()
    for field_type in _MSG_FIELD_TYPE.findall(text):
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)


def _full_text(root: str, extension: str) -> str:
    seen: set[str] = set()
    tag = "MSG" if extension == ".msg" else "IDL"

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFoundError(f"definition of {root} nests too deeply")
        text = _load(type_name, extension)
        out = text
        for dep in _dependencies(text, _split_type(type_name)[0], extension):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{DEFINITION_SEPARATOR}\n{tag}: {dep}\n" + append(dep, depth - 1)
        return out

    if extension == ".msg":
        return append(root, 50)
    return f"{DEFINITION_SEPARATOR}\n{tag}: {root}\n" + append(root, 50)


def message_definition(type_name: str) -> tuple[str, str]:
    """(schema encoding, full concatenated definition) of ``type_name`` ("pkg/msg/Type").

    ``("ros2msg", text)`` from the .msg files, else ``("ros2idl", text)`` from the .idl files.
    Raises :class:`DefinitionNotFoundError` when neither exists.
    """
    try:
        return "ros2msg", _full_text(type_name, ".msg")
    except DefinitionNotFoundError:
        return "ros2idl", _full_text(type_name, ".idl")
