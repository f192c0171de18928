"""Message definitions, RIHS01 type hashes and offered-QoS YAML, from rosbags' typesys (no rclpy).

- :class:`TypeCatalog`: a rosbags typestore (ROS 2 Jazzy's types built in) that also takes the
  types it lacks (``mic_msgs``, any other installed package) from their ``.msg`` (else
  ``.idl``) files in the ament index. Per type it gives what a recording stores: the
  concatenated ``ros2msg`` definition (``Typestore.generate_msgdef``) and the RIHS01 type hash
  (``Typestore.hash_rihs01``); ``tests/test_record_definitions.py`` checks both against the
  type support the ROS wheels and our ``mic_msgs`` build carry.
- :func:`offered_qos` / :func:`qos_profiles_yaml`: one publisher's QoS as rosbags' ``Qos``, and
  the ``offered_qos_profiles`` YAML of a channel (rosbags' bag metadata version 9 layout).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import yaml
from rosbags.interfaces import (
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, TypesysError, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _get_typestore

__all__ = [
    "INFINITE_NS",
    "DefinitionNotFoundError",
    "TypeCatalog",
    "offered_qos",
    "qos_profiles_yaml",
]

INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE {9223372036 s, 854775807 ns}
SCHEMA_ENCODING = "ros2msg"  # what generate_msgdef writes, for .msg and .idl types alike


class DefinitionNotFoundError(LookupError):
    """A type neither in the typestore nor installed (the message says what was looked for)."""


def _installed_types(type_name: str) -> dict[str, Any]:
    """The parse trees of ``pkg/msg/Type`` from its installed .msg (else .idl) file."""
    try:
        from ament_index_python.packages import (  # noqa: PLC0415 (optional: ROS installs only)
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:
        raise DefinitionNotFoundError(f"{type_name}: no ament index to look it up in") from None
    parts = type_name.split("/")
    if len(parts) != 3 or not all(parts):
        raise DefinitionNotFoundError(f"type name not understood: {type_name!r}")
    package, namespace, name = parts
    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError):
        raise DefinitionNotFoundError(f"package {package!r} is not in the ament index") from None
    msg = share / namespace / f"{name}.msg"
    idl = share / namespace / f"{name}.idl"
    try:
        if msg.is_file():
            return dict(get_types_from_msg(msg.read_text(), type_name))
        if idl.is_file():
            return dict(get_types_from_idl(idl.read_text()))
    except (OSError, TypesysError) as exc:
        raise DefinitionNotFoundError(f"{type_name}: {exc}") from None
    raise DefinitionNotFoundError(f"no {msg} nor {idl}")


def _nested(fields: Iterable[tuple[str, Any]]) -> Iterable[str]:
    """The message types that ``fields`` (a rosbags parse tree) refer to."""
    for _name, desc in fields:
        node = desc
        while node[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            node = node[1][0]
        if node[0] == Nodetype.NAME:
            yield str(node[1])


class TypeCatalog:
    """Definitions and type hashes of message types; a type is parsed once, at first use."""

    def __init__(self, store: Stores = Stores.ROS2_JAZZY) -> None:
        self.typestore = _get_typestore(store)
        self._definitions: dict[str, str] = {}

    def _ensure(self, type_name: str) -> None:
        """Register ``type_name`` and what it refers to, from the installed files if needed."""
        known = self.typestore.fielddefs
        if type_name in known:
            return
        found: dict[str, Any] = {}
        pending = [type_name]
        while pending:
            name = pending.pop()
            if name in known or name in found:
                continue
            types = _installed_types(name)
            found.update(types)
            for _consts, fields in types.values():
                pending.extend(_nested(fields))
        self.typestore.register(found)

    def definition(self, type_name: str) -> str:
        """The concatenated ``ros2msg`` definition of ``pkg/msg/Type``, dependencies included."""
        text = self._definitions.get(type_name)
        if text is None:
            self._ensure(type_name)
            text, _md5 = self.typestore.generate_msgdef(type_name, ros_version=2)
            self._definitions[type_name] = text
        return text

    def type_hash(self, type_name: str) -> str:
        """``RIHS01_<sha256>`` of ``pkg/msg/Type``, as ``rosidl`` computes it."""
        self._ensure(type_name)
        return str(self.typestore.hash_rihs01(type_name))


def _time(ns: int) -> QosTime:
    return QosTime(*divmod(int(ns), 1_000_000_000))


def offered_qos(
    *,
    history: str = "unknown",
    depth: int = 0,
    reliability: str = "reliable",
    durability: str = "volatile",
    deadline_ns: int = INFINITE_NS,
    lifespan_ns: int = INFINITE_NS,
    liveliness: str = "automatic",
    liveliness_lease_duration_ns: int = INFINITE_NS,
    avoid_ros_namespace_conventions: bool = False,
) -> Qos:
    """One publisher's QoS (policies by their rmw names, e.g. ``keep_last``, ``best_effort``;
    durations [ns]) as rosbags' ``Qos``; a name rosbags does not know is ``unknown``."""

    def policy(kind: Any, name: str) -> Any:
        return kind.__members__.get(name.upper(), kind.UNKNOWN)

    return Qos(
        policy(QosHistory, history),
        int(depth),
        policy(QosReliability, reliability),
        policy(QosDurability, durability),
        _time(deadline_ns),
        _time(lifespan_ns),
        policy(QosLiveliness, liveliness),
        _time(liveliness_lease_duration_ns),
        bool(avoid_ros_namespace_conventions),
    )


def qos_profiles_yaml(profiles: Sequence[Qos]) -> str:
    """A channel's ``offered_qos_profiles`` metadata: the YAML list rosbag2 (Jazzy) writes,
    "" when there is none."""
    if not profiles:
        return ""
    return yaml.safe_dump(dump_qos_v9(list(profiles)), sort_keys=False)
