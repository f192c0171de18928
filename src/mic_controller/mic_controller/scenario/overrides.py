"""Overrides of a scenario file: its ``world:`` section and ``--set KEY=VALUE``.

A scenario file describes the controller's model of a run; its ``world:`` section says where
the simulated world differs from that model (``world: {object: {mass: 2.6}}``: mic_node plans
with the file's 2.0 kg, sim_node simulates 2.6 kg). A ``--set KEY=VALUE`` changes the file as
loaded, without editing it. From one file and its overrides come two *views*, each a complete
scenario mapping that :func:`~mic_controller.scenario.parse.parse_scenario` validates like any
file:

- the **controller view**: the file without ``world:``, then every ``--set`` whose key does
  not start with ``world.``, in order;
- the **world view**: the controller view, then the ``world:`` section merged in, then every
  ``--set world.KEY=VALUE``, in order, merged as ``KEY=VALUE`` would be.

So ``--set object.mass=3`` changes both views (the world's too, unless ``world:`` sets
``object.mass``: that still wins there), and ``--set world.object.mass=3`` only the world's;
a ``--set`` is an edit of the file, ``world.`` keys edit its ``world:`` section.

Merge rules (the same for ``world:`` and ``--set``):

- **mappings merge key by key**: ``world: {object: {mass: 2.6}}`` changes the mass and keeps
  the object's other keys; a key the file does not have is added (and then validated: one the
  scenario does not know is refused);
- **list items are addressed** by their ``name`` (arms) or ``arm`` (grasps) or by their index
  from 0 (``arms.right.initial_q``, ``arms.0.initial_q``, ``world: {grasps: {left: {damping:
  [...]}}}``); a name is tried before an index; an item that does not exist is refused (a list
  cannot grow this way: give the whole list);
- **anything else is replaced whole**: a number, a string, ``null``, and a list (a leaf list
  such as ``initial_q``, or a list of items given as a list, ``world: {grasps: [...]}``).

``world:`` may set anything the simulator reads, its own sections too (``plant``, ``sensors``,
``obstacle``, ``actuator``, ``watchdog``, ``duration_s``, ``physics``), and the shared ones
(``arms``, ``object``, ``grasps``); ``controller`` and ``trajectory`` are mic_node's alone, so
a ``world:`` key under them is refused. Every problem is one
:class:`~mic_controller.scenario.keys.ScenarioError` line that names the key as the override
wrote it: ``dual_arm_box.yaml: world.objekt.mass: unknown key objekt``, ``dual_arm_box.yaml:
--set controller.estimator: must be one of exact, ..., got 'magic'``,
``--set nothing: expected KEY=VALUE``.

Values of ``--set`` are YAML, read like the file (:func:`~.yaml_io.read_yaml`): ``2.6``, ``fd1``,
``true``, ``[400,400,400,5,5,5]``, ``{mass: 2.6}`` (a mapping merges key by key).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator, Mapping
from typing import Any, NamedTuple

import yaml

from mic_controller.scenario.keys import Origin, ScenarioError, Tracked
from mic_controller.scenario.yaml_io import read_yaml

WORLD = "world"
"""The section of a file that only the simulator's view takes."""

CONTROLLER_ONLY = ("controller", "trajectory")
"""The sections the simulator does not read: a ``world:`` key under them is refused."""

_INDEX = re.compile(r"[0-9]+")


class Override(NamedTuple):
    """One ``--set KEY=VALUE``: the dotted key split (``("world", "object", "mass")``) and the
    value as YAML read it (``2.6``)."""

    path: tuple[str, ...]
    value: Any

    @property
    def key(self) -> str:
        """The dotted key, ``world.object.mass``."""
        return ".".join(self.path)


class Views(NamedTuple):
    """The two scenario mappings of one file and its overrides (see the module docstring)."""

    controller: Tracked
    world: Tracked


def parse_override(text: str, flag: str = "--set") -> Override:
    """``KEY=VALUE`` as an :class:`Override`; ScenarioError (one line, ``flag`` first) if it is
    not ``KEY=VALUE`` or the value is not YAML."""
    key, sep, value_text = text.partition("=")
    path = tuple(part.strip() for part in key.split("."))
    if not sep or not key.strip():
        raise ScenarioError(f"{flag} {text}: expected KEY=VALUE (such as world.object.mass=2.6)")
    if not all(path):
        raise ScenarioError(f"{flag} {key.strip()}: a dotted key has no empty parts")
    try:
        value = read_yaml(value_text)
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or "cannot be parsed"
        raise ScenarioError(f"{flag} {'.'.join(path)}: value not valid YAML: {problem}") from None
    return Override(path, value)


def as_override(item: str | Override, flag: str = "--set") -> Override:
    """``item`` as an :class:`Override` (a string parsed by :func:`parse_override`)."""
    if isinstance(item, str):
        return parse_override(item, flag)
    override = Override(tuple(str(part) for part in item[0]), item[1])
    if not override.path or not all(override.path):
        raise ScenarioError(f"{flag} {override.key}: a dotted key has no empty parts")
    return override


def tracked(value: Any) -> Any:
    """A deep copy of ``value`` with every mapping a :class:`Tracked` (string keys), the
    origins of tracked ones kept."""
    if isinstance(value, Mapping):
        copy = Tracked((str(k), tracked(v)) for k, v in value.items())
        if isinstance(value, Tracked):
            copy.origins.update(value.origins)
        return copy
    if isinstance(value, list):
        return [tracked(v) for v in value]
    return value


def plain(value: Any) -> Any:
    """A deep copy of ``value`` with plain dicts and lists (to write it as YAML)."""
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def views(
    data: Any, source: str, overrides: Iterable[str | Override] = (), flag: str = "--set"
) -> Views:
    """The controller's and the world's scenario mappings of a file's parsed YAML ``data``
    (named ``source`` in errors) and its ``overrides``, merged but not validated."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: <top level>: expected a mapping, got {type(data).__name__}")
    items = [as_override(o, flag) for o in overrides]
    controller = tracked(data)
    world_section = controller.pop(WORLD, None)
    for item in items:
        if item.path[0] != WORLD:
            merge(controller, item.path, item.value, f"{flag} ", source)
    world = tracked(controller)
    if world_section is not None:
        merge_world(world, (), world_section, f"{WORLD}.", source)
    for item in items:
        if item.path[0] == WORLD:
            merge_world(world, item.path[1:], item.value, f"{flag} {WORLD}.", source)
    return Views(controller, world)


def merge(data: Tracked, path: tuple[str, ...], value: Any, prefix: str, source: str) -> None:
    """``value`` set at ``path`` in ``data`` by the merge rules; the keys it sets remember that
    ``prefix`` + the dotted path set them (``--set arms.right.initial_q``)."""
    for leaf_path, leaf in _leaves(path, value):
        if not leaf_path:
            raise ScenarioError(
                f"{source}: {prefix.rstrip('.')}: expected a mapping, got {type(leaf).__name__}"
            )
        _assign(data, leaf_path, leaf, prefix, source)


def merge_world(data: Tracked, path: tuple[str, ...], value: Any, prefix: str, source: str) -> None:
    """:func:`merge` for ``world:``: also refuses the sections only the controller reads."""
    for leaf_path, leaf in _leaves(path, value):
        if leaf_path and leaf_path[0] in CONTROLLER_ONLY:
            raise ScenarioError(
                f"{source}: {prefix}{'.'.join(leaf_path)}: the simulator does not read "
                f"{leaf_path[0]} (set it without {WORLD}.)"
            )
        merge(data, leaf_path, leaf, prefix, source)


def _leaves(path: tuple[str, ...], value: Any) -> Iterator[tuple[tuple[str, ...], Any]]:
    """(path, value) of every non-mapping (or empty mapping) under ``value``."""
    if isinstance(value, Mapping) and value:
        for key, item in value.items():
            yield from _leaves((*path, str(key)), item)
    elif not (isinstance(value, Mapping) and not path):  # an empty mapping at the top: nothing
        yield path, value


def _assign(data: Tracked, path: tuple[str, ...], value: Any, prefix: str, source: str) -> None:
    label = prefix + ".".join(path)
    node: Any = data
    for i, part in enumerate(path):
        where = prefix + ".".join(path[: i + 1])
        last = i == len(path) - 1
        if isinstance(node, Tracked):
            if last:
                if isinstance(value, Mapping) and isinstance(node.get(part), Mapping):
                    return  # an empty mapping merged into a mapping
                node[part] = tracked(value)
                node.origins[part] = Origin(where, label)
                return
            if node.get(part) is None:  # a mapping that is not there yet
                node[part] = Tracked()
                node.origins[part] = Origin(where, label)
            node = node[part]
        elif isinstance(node, list):
            index = _item(node, part, label, source)
            if last:
                node[index] = tracked(value)
                return
            node = node[index]
        else:
            parent = ".".join(path[:i])  # not 0: the top level is a mapping
            raise ScenarioError(
                f"{source}: {label}: {parent} is {_kind(node)}, which has no key {part}"
            )


def _item(items: list[Any], part: str, label: str, source: str) -> int:
    """The index of the item of ``items`` that ``part`` names (name, arm or index)."""
    named = [
        i
        for i, item in enumerate(items)
        if isinstance(item, Mapping) and part in (item.get("name"), item.get("arm"))
    ]
    if len(named) > 1:
        raise ScenarioError(f"{source}: {label}: {part} names {len(named)} list items")
    if named:
        return named[0]
    if _INDEX.fullmatch(part) and int(part) < len(items):
        return int(part)
    names = [
        str(item.get("name", item.get("arm")))
        for item in items
        if isinstance(item, Mapping) and ("name" in item or "arm" in item)
    ]
    have = f"{', '.join(names)}, or " if names else ""
    index = f"an index from 0 to {len(items) - 1}" if items else "none: the list is empty"
    raise ScenarioError(f"{source}: {label}: unknown list item {part} (items: {have}{index})")


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    return f"a {type(value).__name__}"
