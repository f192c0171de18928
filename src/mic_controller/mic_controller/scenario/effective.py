"""Effective scenarios: each view of a scenario file with its overrides (what one node sees)
written as a scenario file of its own, without ``world:``, that
:func:`~mic_controller.scenario.loader.load_scenario` loads back to an equal
:class:`~mic_controller.scenario.schema.Scenario` (its ``source`` and ``raw`` aside). mic_run
writes both into the run folder and starts each node on its own file.

Resource paths relative to the scenario file (``arms[].urdf``) are written absolute, so the
effective file works from any folder; ``package://`` and ``pybullet_data://`` references are
kept as they are (they resolve anywhere).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

from mic_controller.scenario.files import resolve_resource
from mic_controller.scenario.loader import ScenarioViews, View
from mic_controller.scenario.overrides import Override, plain
from mic_controller.scenario.schema import Scenario
from mic_controller.scenario.yaml_io import dump_yaml, inline_yaml

RESOURCE_SCHEMES = ("package://", "pybullet_data://")
"""References that do not depend on the scenario file's folder."""

_SEES = {"controller": "mic_node's model", "world": "sim_node's world"}


class EffectiveFiles(NamedTuple):
    """The effective scenario files of a run."""

    controller: Path
    world: Path


def effective_data(scenario: Scenario) -> dict[str, Any]:
    """The mapping ``scenario`` was parsed from, plain, its relative URDF paths absolute."""
    data: dict[str, Any] = plain(scenario.raw)
    base = scenario.source.parent
    for arm in data.get("arms") or []:
        urdf = arm.get("urdf") if isinstance(arm, dict) else None
        if isinstance(urdf, str) and not urdf.startswith(RESOURCE_SCHEMES):
            arm["urdf"] = str(Path(resolve_resource(urdf, base)).absolute())
    return data


def effective_yaml(
    scenario: Scenario, view: View = "controller", overrides: tuple[Override, ...] = ()
) -> str:
    """``scenario`` as a scenario file, headed by comments saying what it was made from."""
    header = [
        f"# The effective {view} scenario ({_SEES[view]}), written by mic_controller.scenario",
        f"# from {scenario.source}"
        + (", its world: section merged in" if view == "world" else ", without world:"),
        *(f"#   --set {o.key}={inline_yaml(o.value)}" for o in overrides),
    ]
    return "\n".join(header) + "\n" + dump_yaml(effective_data(scenario))


def write_effective(
    scenarios: ScenarioViews, directory: str | Path, stem: str | None = None
) -> EffectiveFiles:
    """Write both views of ``scenarios`` (:func:`~mic_controller.scenario.loader.load_views`)
    into ``directory`` (made if missing) as ``<stem>.controller.yaml`` and
    ``<stem>.world.yaml``, ``stem`` by default the scenario's name; returns their paths."""
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    stem = stem or scenarios.controller.name
    paths = EffectiveFiles(folder / f"{stem}.controller.yaml", folder / f"{stem}.world.yaml")
    files: tuple[tuple[Path, View, Scenario], ...] = (
        (paths.controller, "controller", scenarios.controller),
        (paths.world, "world", scenarios.world),
    )
    for path, view, scenario in files:
        path.write_text(effective_yaml(scenario, view, scenarios.overrides))
    return paths
