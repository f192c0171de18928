"""Every key of every shipped scenario, broken three ways: a wrong type, a missing value, a
non-finite or out-of-range number. Expected: the file is either still valid (an optional key,
a number with no range) or refused with a ScenarioError that names that key -- never another
exception (which a node would turn into a traceback). The nodes print that one line and exit 2
(tests/test_sim_node.py, tests/test_mic_node.py)."""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from mic_controller.scenario import ScenarioError, find_scenario, parse_scenario, read_yaml

# Every shipped scenario.
SCENARIOS = tuple(
    sorted(
        p.stem for p in (Path(__file__).resolve().parents[2] / "config/scenarios").glob("*.yaml")
    )
)


def leaves(data: Any, path: str = "") -> Iterator[tuple[str, list[str | int]]]:
    """(error path as the loader writes it, key list) of every scalar or list-of-scalars."""
    if isinstance(data, dict):
        for key, value in data.items():
            yield from leaves_at(value, f"{path}.{key}" if path else key, [key])
    return


def leaves_at(value: Any, path: str, keys: list[str | int]) -> Iterator[tuple[str, list[Any]]]:
    if isinstance(value, dict):
        for sub_path, sub_keys in leaves(value, path):
            yield sub_path, keys + sub_keys
    elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        for i, item in enumerate(value):
            for sub_path, sub_keys in leaves(item, f"{path}[{i}]"):
                yield sub_path, [*keys, i, *sub_keys]
    else:
        yield path, keys


def cases(only_numbers: bool = False) -> Iterator[Any]:
    for name in SCENARIOS:
        path = find_scenario(name)
        data = read_yaml(path.read_text())
        for error_path, keys in leaves(data):
            value = data
            for k in keys:
                value = value[k]
            if not only_numbers or numeric(value):
                yield pytest.param(name, error_path, keys, id=f"{name}:{error_path}")


def edited(name: str, keys: list[Any], value: Any) -> tuple[dict[str, Any], Path]:
    path = find_scenario(name)
    data = copy.deepcopy(read_yaml(path.read_text()))
    target = data
    for k in keys[:-1]:
        target = target[k]
    if value is KeyError:
        del target[keys[-1]]
    else:
        target[keys[-1]] = value(target[keys[-1]]) if callable(value) else value
    return data, path


def refused_naming(data: dict[str, Any], source: Path, error_path: str) -> bool:
    """True if refused naming ``error_path`` (or a key inside it); False if accepted."""
    try:
        parse_scenario(data, source)
    except ScenarioError as exc:
        where = str(exc).split(": ")[1]
        assert where == error_path or where.startswith((f"{error_path}.", f"{error_path}[")), exc
        return True
    return False


@pytest.mark.parametrize(("name", "error_path", "keys"), list(cases()))
def test_a_wrong_type_is_refused_naming_the_key(
    name: str, error_path: str, keys: list[Any]
) -> None:
    data, source = edited(name, keys, {"not": "this"})
    assert refused_naming(data, source, error_path)


@pytest.mark.parametrize(("name", "error_path", "keys"), list(cases()))
def test_a_missing_value_is_defaulted_or_refused_naming_the_key(
    name: str, error_path: str, keys: list[Any]
) -> None:
    data, source = edited(name, keys, KeyError)
    try:
        parse_scenario(data, source)
    except ScenarioError as exc:
        # Refused: it names the key, or (a required group changed shape) its parent.
        parent = error_path.rsplit(".", 1)[0] if "." in error_path else "<top level>"
        assert error_path in str(exc) or parent in str(exc), exc


def numeric(value: Any) -> bool:
    items = value if isinstance(value, list) else [value]
    return bool(items) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in items
    )


@pytest.mark.parametrize(("name", "error_path", "keys"), list(cases(only_numbers=True)))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -1e300])
def test_a_non_finite_or_absurd_number_is_refused_or_harmless(
    name: str, error_path: str, keys: list[Any], bad: float
) -> None:
    data, _ = edited(name, keys, lambda v: v)
    target = data
    for k in keys:
        target = target[k]
    replace = (lambda v: [bad] * len(v)) if isinstance(target, list) else bad
    data, source = edited(name, keys, replace)
    refused = refused_naming(data, source, error_path)
    if not math.isfinite(bad):
        assert refused, f"{error_path} = {bad} was accepted"
