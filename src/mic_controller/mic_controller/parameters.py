"""Declarative node parameters: one spec per node, ROS-free.

A node lists its parameters once, as :class:`Param` entries of a :class:`ParamSpec`: name,
type, default, range or choices, description, and whether a running node takes a new value
(``live``). Everything else comes from the spec: the declaration and its descriptor
(:func:`mic_controller.ros_runtime.declare_spec`, what ``ros2 param describe`` shows), the
check of each value at start and on a live ``set``, and the one-line error that names the
parameter. The same spec serves ``mic_node`` and ``sim_node``; this module needs no ROS, so
the checks are tested without DDS.

Types, in the ROS parameter types they declare:

==============  ==================  ============================================
``kind``        ROS type            a value is accepted when
==============  ==================  ============================================
``"string"``    STRING              a str, in ``choices`` when given
``"bool"``      BOOL                a bool
``"integer"``   INTEGER             an int within [``minimum``, ``maximum``]
``"double"``    DOUBLE              a finite number within the range (an int is
                                    taken as a float)
``"doubles"``   DOUBLE_ARRAY        ``length`` finite numbers, each within range
==============  ==================  ============================================
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

Kind = Literal["string", "bool", "integer", "double", "doubles"]


class ParameterError(ValueError):
    """A parameter value the spec refuses; the message names the parameter, in one line."""


@dataclass(frozen=True)
class Param:
    """One parameter: ``default`` may be overridden per node instance (a scenario's value)
    through :meth:`ParamSpec.defaults`."""

    name: str
    kind: Kind
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    length: int | None = None  # doubles: the number of values
    live: bool = False  # a running node takes a new value on its next tick

    def __post_init__(self) -> None:
        if self.choices and self.kind != "string":
            raise ValueError(f"parameter spec '{self.name}': choices are for strings")
        if self.length is not None and self.kind != "doubles":
            raise ValueError(f"parameter spec '{self.name}': length is for doubles")

    def constraints(self) -> str:
        """The accepted values in words, for the descriptor's ``additional_constraints``."""
        parts = []
        if self.choices:
            parts.append(_choices_text(self.choices))
        if self.length is not None:
            parts.append(f"{self.length} numbers")
        if self.minimum is not None or self.maximum is not None:
            low = "-inf" if self.minimum is None else f"{self.minimum:g}"
            high = "inf" if self.maximum is None else f"{self.maximum:g}"
            parts.append(f"within [{low}, {high}]")
        parts.append("live-changeable" if self.live else "read at start")
        return "; ".join(parts)

    def check(self, value: Any) -> Any:
        """``value`` as the node uses it (an int taken as a float for a double, a tuple for
        doubles), or :class:`ParameterError` naming the parameter and what it must be."""
        checker = _CHECKS[self.kind]
        return checker(self, value)

    def error(self, what: str, value: Any) -> ParameterError:
        return ParameterError(f"parameter '{self.name}' must be {what}, got {value!r}")


def _choices_text(choices: Sequence[str]) -> str:
    """``a or b``, or ``one of a, b, c``; ``(or empty)`` when the empty string is a choice."""
    named = [c for c in choices if c]
    text = f"{named[0]} or {named[1]}" if len(named) == 2 else f"one of {', '.join(named)}"
    return text + (" (or empty)" if "" in choices else "")


def _check_range(param: Param, value: float, shown: Any) -> None:
    low, high = param.minimum, param.maximum
    if low is not None and value < low:
        raise param.error(f">= {low:g}", shown)
    if high is not None and value > high:
        raise param.error(f"<= {high:g}", shown)


def _check_string(param: Param, value: Any) -> str:
    if not isinstance(value, str):
        raise param.error("a string", value)
    if param.choices and value not in param.choices:
        raise param.error(_choices_text(param.choices), value)
    return value


def _check_bool(param: Param, value: Any) -> bool:
    if not isinstance(value, bool):
        raise param.error("true or false", value)
    return value


def _check_integer(param: Param, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise param.error("an integer", value)
    _check_range(param, value, value)
    return value


def _check_double(param: Param, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise param.error("a finite number", value)
    _check_range(param, float(value), value)
    return float(value)


def _check_doubles(param: Param, value: Any) -> tuple[float, ...]:
    try:
        values = tuple(value)
    except TypeError:
        raise param.error(_doubles_text(param), value) from None
    shown = list(values)
    if (param.length is not None and len(values) != param.length) or not all(
        not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v) for v in values
    ):
        raise param.error(_doubles_text(param), shown)
    for v in values:
        _check_range(param, float(v), shown)
    return tuple(float(v) for v in values)


def _doubles_text(param: Param) -> str:
    return f"{param.length} finite numbers" if param.length is not None else "finite numbers"


_CHECKS = {
    "string": _check_string,
    "bool": _check_bool,
    "integer": _check_integer,
    "double": _check_double,
    "doubles": _check_doubles,
}


@dataclass(frozen=True)
class ParamSpec:
    """A node's parameters, in declaration order."""

    node: str
    params: tuple[Param, ...]
    _by_name: dict[str, Param] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_name = {p.name: p for p in self.params}
        if len(by_name) != len(self.params):
            raise ValueError(f"parameter spec of {self.node}: a name is listed twice")
        object.__setattr__(self, "_by_name", by_name)

    def __iter__(self) -> Iterator[Param]:
        return iter(self.params)

    def __getitem__(self, name: str) -> Param:
        return self._by_name[name]

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def names(self) -> list[str]:
        return [p.name for p in self.params]

    def part(self, names: Sequence[str]) -> ParamSpec:
        """The parameters ``names`` alone, in this spec's order (a node that must read one
        before it knows the others' defaults declares it first)."""
        return ParamSpec(self.node, tuple(p for p in self.params if p.name in names))

    def defaults(self, overrides: Mapping[str, Any]) -> dict[str, Any]:
        """Each parameter's default, ``overrides`` (e.g. the scenario's values) taking
        precedence; an override for a parameter the spec lacks is a programming error."""
        unknown = set(overrides) - set(self._by_name)
        if unknown:
            raise KeyError(f"{self.node}: no parameter {sorted(unknown)}")
        return {p.name: overrides.get(p.name, p.default) for p in self.params}

    def check(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Every value checked (:meth:`Param.check`); the first refusal raises."""
        return {name: self[name].check(value) for name, value in values.items()}
