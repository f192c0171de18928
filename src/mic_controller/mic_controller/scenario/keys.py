"""Reading a scenario's YAML mapping key by key: each value is type- and range-checked, and
every problem is one :class:`ScenarioError` line naming the file, the key path and the problem
(``paper_1dof.yaml: arms[0].initial_q: expected 1 numbers, got 2``). A mapping's keys that no
reader asked for are refused as unknown (:func:`with_node`).

A key that an override set (``world:`` or ``--set``, :mod:`mic_controller.scenario.overrides`)
is named as the override wrote it: its mapping is a :class:`Tracked` dict that keeps each such
key's :class:`Origin` (``world.object.mass``, ``--set arms.right.initial_q``).

The units are the schema's (:mod:`mic_controller.scenario.schema`); nothing here knows them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple, TypeVar

import numpy as np

T = TypeVar("T")


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file, key and problem."""


class Origin(NamedTuple):
    """Where an override set a key: ``where`` is the key itself in the override's words
    (``world.obstacle``), ``label`` the whole override that set it (``world.obstacle.type``)."""

    where: str
    label: str


class Tracked(dict[str, Any]):
    """A scenario mapping that remembers which of its keys an override set (``origins``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.origins: dict[str, Origin] = {}


def origin_of(data: Any, key: str) -> Origin | None:
    """The :class:`Origin` of ``data[key]`` if an override set it, else None."""
    return data.origins.get(key) if isinstance(data, Tracked) else None


class Node:
    """A YAML mapping with its key path, so that every error can name the key."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        self.path = path
        self.source = source
        if not isinstance(data, Mapping):
            self.fail(f"expected a mapping, got {type(data).__name__}")
        self.data: Mapping[str, Any] = data
        self._used: set[str] = set()

    def key(self, name: str) -> str:
        origin = origin_of(self.data, name)
        if origin is not None:
            return origin.where
        return f"{self.path}.{name}" if self.path else name

    def fail(self, message: str, key: str | None = None) -> None:
        where = self.key(key) if key else (self.path or "<top level>")
        raise ScenarioError(f"{self.source}: {where}: {message}")

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = ...) -> Any:
        self._used.add(name)
        if name not in self.data or self.data[name] is None:
            if default is ...:
                self.fail("missing value", name)
            return default
        return self.data[name]

    def child(self, name: str, default: Any = ...) -> Node:
        return Node(self.raw(name, default), self.key(name), self.source)

    def children(self, name: str) -> list[Node]:
        items = self.raw(name)
        if not isinstance(items, list) or not items:
            self.fail("expected a non-empty list", name)
        return [Node(item, f"{self.key(name)}[{i}]", self.source) for i, item in enumerate(items)]

    def number(
        self,
        name: str,
        default: float | None = None,
        minimum: float | None = None,
        maximum: float | None = None,
        exclusive_minimum: bool = False,
    ) -> float:
        value = self.raw(name, ... if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(f"expected a number, got {value!r}", name)
        number = float(value)
        if not math.isfinite(number):
            self.fail(f"expected a finite number, got {value!r}", name)
        if minimum is not None and (number < minimum or (exclusive_minimum and number == minimum)):
            self.fail(
                f"must be {'>' if exclusive_minimum else '>='} {minimum:g}, got {value!r}", name
            )
        if maximum is not None and number > maximum:
            self.fail(f"must be <= {maximum:g}, got {value!r}", name)
        return number

    def integer(self, name: str, default: int | None = None, minimum: int | None = None) -> int:
        value = self.raw(name, ... if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"expected an integer, got {value!r}", name)
        if minimum is not None and value < minimum:
            self.fail(f"must be >= {minimum}, got {value!r}", name)
        return int(value)

    def string(
        self, name: str, default: str | None = None, choices: Sequence[str] | None = None
    ) -> str:
        value = self.raw(name, ... if default is None else default)
        if not isinstance(value, str) or not value:
            self.fail(f"expected a non-empty string, got {value!r}", name)
        if choices is not None and value not in choices:
            self.fail(f"must be one of {', '.join(choices)}, got {value!r}", name)
        return str(value)

    def boolean(self, name: str, default: bool | None = None) -> bool:
        value = self.raw(name, ... if default is None else default)
        if not isinstance(value, bool):
            self.fail(f"expected true or false, got {value!r}", name)
        return bool(value)

    def vector(
        self,
        name: str,
        length: int | None = None,
        default: Sequence[float] | None = None,
        minimum: float | None = None,
    ) -> np.ndarray:
        value = self.raw(name, ... if default is None else list(default))
        if isinstance(value, int | float) and not isinstance(value, bool) and length is not None:
            value = [value] * length  # a scalar for a whole vector
        if not isinstance(value, list) or any(
            isinstance(v, bool) or not isinstance(v, int | float) for v in value
        ):
            self.fail(f"expected a list of numbers, got {value!r}", name)
        if length is not None and len(value) != length:
            self.fail(f"expected {length} numbers, got {len(value)}", name)
        array = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(array)):
            self.fail(f"expected finite numbers, got {value!r}", name)
        if minimum is not None and np.any(array < minimum):
            self.fail(f"every entry must be >= {minimum:g}, got {value!r}", name)
        return array

    def strings(self, name: str, default: Sequence[str] | None = None) -> list[str]:
        value = self.raw(name, ... if default is None else list(default))
        if (
            not isinstance(value, list)
            or not value
            or any(not isinstance(v, str) or not v for v in value)
        ):
            self.fail(f"expected a non-empty list of names, got {value!r}", name)
        if len(set(value)) != len(value):
            self.fail(f"names must be unique, got {value!r}", name)
        return [str(v) for v in value]

    def check_unknown(self) -> None:
        unknown = sorted(set(self.data) - self._used, key=str)
        for name in unknown:
            origin = origin_of(self.data, name)
            if origin is not None:  # named as the override wrote it
                raise ScenarioError(f"{self.source}: {origin.label}: unknown key {name}")
        if unknown:
            self.fail(f"unknown key(s) {', '.join(map(str, unknown))}")


def with_node(node: Node, build: Callable[[Node], T]) -> T:
    """``build(node)``, then the keys of ``node`` that ``build`` did not read refused."""
    result = build(node)
    node.check_unknown()
    return result
