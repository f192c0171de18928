"""Message definitions: a type's full ``.msg`` text, looked up as rosbag2 does, and parsed.

- :func:`message_definition`: the definition rosbag2's MCAP storage writes as a channel's
  schema (like its ``LocalMessageDefinitionSource``): the type's ``.msg`` text from the
  ament index, then for every dependency (depth first, each once, in sorted order per level)
  a line of 80 ``=``, ``MSG: pkg/Type`` and that type's text. Falls back to the ``.idl``
  files (encoding ``ros2idl``).
- :func:`parse_schema`: such a ``ros2msg`` text back into the fields of every type in it
  (constants and comments dropped, default values ignored), which :mod:`.cdr` walks.

Own code where mcap_ros2 and rosbags (test and bench dependencies only, which check this
module) also parse such texts: the CDR walk of :mod:`.cdr` needs each type's fields in order
with their array kinds, a table their parsers keep inside their own deserializers; the
recorder writes the text as rosbag2 builds it from the installed files. No rclpy here.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

# Before each dependency's section of a definition text, on a line of its own.
DEFINITION_SEPARATOR = "=" * 80
PRIMITIVES = frozenset(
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
        "wstring",
    ]
)
_SECTION = re.compile(rf"^{DEFINITION_SEPARATOR}\s*$", re.MULTILINE)
_TYPE = re.compile(r"^([A-Za-z][\w/]*?)(<=\d+)?(\[(<=)?(\d*)\])?$")


class SchemaError(ValueError):
    """A message definition that cannot be parsed."""


@dataclass(frozen=True)
class Field:
    """One field: ``type`` is a primitive name or ``pkg/Type``; ``array`` is None (single),
    -1 (sequence, bounded or not) or the fixed length."""

    name: str
    type: str
    array: int | None = None


@dataclass(frozen=True)
class MsgSpec:
    """A message type's fields, in order."""

    name: str
    fields: tuple[Field, ...]


def normalize(type_name: str) -> str:
    """``pkg/msg/Type`` -> ``pkg/Type`` (the key used in :func:`parse_schema`'s result)."""
    parts = type_name.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) == 3 else type_name


def _parse_type(token: str, package: str) -> tuple[str, int | None]:
    match = _TYPE.match(token)
    if match is None:
        raise SchemaError(f"field type not understood: {token!r}")
    base, _bound, array, _le, size = match.groups()
    if base not in PRIMITIVES:
        if "/" not in base:
            base = "std_msgs/Header" if base == "Header" else f"{package}/{base}"
        base = normalize(base)
    if array is None:
        return base, None
    return base, (-1 if (_le or not size) else int(size))


def _parse_text(name: str, text: str) -> MsgSpec:
    package = name.split("/", maxsplit=1)[0]
    fields: list[Field] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) < 2:
            raise SchemaError(f"{name}: line not understood: {raw!r}")
        type_token, rest = parts
        bits = rest.split(None, 1)
        field_name, after = bits[0], (bits[1] if len(bits) > 1 else "")
        if "=" in field_name or after.lstrip().startswith("="):
            continue  # a constant: "uint32 STATUS_OK = 0" or "int8 A=1"
        base, array = _parse_type(type_token, package)
        fields.append(Field(field_name, base, array))
    return MsgSpec(name, tuple(fields))


def parse_schema(root_type: str, text: str) -> dict[str, MsgSpec]:
    """Every type defined in ``text`` (the root one and its dependencies), by ``pkg/Type``."""
    root = normalize(root_type)
    sections = _SECTION.split(text)
    specs = {root: _parse_text(root, sections[0])}
    for section in sections[1:]:
        body = section.lstrip("\n")
        header, _, rest = body.partition("\n")
        if not header.startswith("MSG:"):
            raise SchemaError(f"{root_type}: dependency section without 'MSG:' ({header!r})")
        dep = normalize(header[4:].strip())
        specs[dep] = _parse_text(dep, rest)
    missing = {
        f.type
        for spec in specs.values()
        for f in spec.fields
        if f.type not in PRIMITIVES and f.type not in specs
    }
    if missing:
        raise SchemaError(f"{root_type}: no definition for {', '.join(sorted(missing))}")
    return specs


# --- looking definitions up, as rosbag2 does --------------------------------------------
# The primitive types rosbag2's dependency scan skips: PRIMITIVES but wstring (a wstring field
# is looked up as a type, as rosbag2 does).
_ROSBAG2_PRIMITIVES = PRIMITIVES - {"wstring"}
# Field types in a .msg ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), as rosbag2 matches them.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")
_TYPE_NAME = re.compile(
    r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?([a-zA-Z][a-zA-Z0-9_]*)$"
)


class DefinitionNotFoundError(LookupError):
    """No .msg/.idl file for a type in the ament index."""


def type_name_of(msg_type: Any) -> str:
    """``"pkg/msg/Type"`` of a rosidl Python message class."""
    package = msg_type.__module__.split(".", 1)[0]
    return f"{package}/msg/{msg_type.__name__}"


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
        if field_type in _ROSBAG2_PRIMITIVES:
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
