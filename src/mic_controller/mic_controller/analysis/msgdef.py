"""Parse ``ros2msg`` schemas: the concatenated .msg definitions rosbag2 stores in MCAP.

The text is the root type's .msg, then sections ``====...`` / ``MSG: pkg/Type`` / text for
each dependency. Constants and comments are dropped; default values are ignored.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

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
_SECTION = re.compile(r"^={80}\s*$", re.MULTILINE)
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
