"""Effective scenarios: each view of a file and its overrides written as a scenario file of its
own (no ``world:``, relative URDFs made absolute), which load_scenario loads back to an equal
Scenario; and the shipped scenarios load unchanged through the views."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mic_controller.scenario import (
    Scenario,
    ScenarioViews,
    dump_yaml,
    effective_data,
    effective_yaml,
    find_scenario,
    load_scenario,
    load_views,
    parse_scenario,
    read_yaml,
    resolve_resource,
    write_effective,
)

# Every shipped scenario.
SCENARIOS = tuple(
    sorted(
        p.stem for p in (Path(__file__).resolve().parents[2] / "config/scenarios").glob("*.yaml")
    )
)


def assert_same(a: Any, b: Any, where: str = "scenario") -> None:
    """``a`` and ``b`` equal field by field (arrays exactly), a Scenario's source and raw aside."""
    assert type(a) is type(b), where
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            if isinstance(a, Scenario) and f.name in ("source", "raw"):
                continue
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


def round_trip(views: ScenarioViews, folder: Path) -> tuple[Scenario, Scenario]:
    files = write_effective(views, folder)
    for path in files:
        assert "world" not in read_yaml(path.read_text())
    return load_scenario(files.controller), load_scenario(files.world)


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_shipped_scenario_loads_unchanged(name: str) -> None:
    """Without world: or overrides, both views are the file as parse_scenario reads it."""
    path = find_scenario(name).resolve()
    data = read_yaml(path.read_text())
    file = parse_scenario(data, path)
    views = load_views(name)
    for scenario in (load_scenario(name), views.controller, views.world):
        assert_same(scenario, file)
        assert scenario.source == path
        assert scenario.raw == data


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_shipped_scenarios_effective_files_load_back_equal(name: str, tmp_path: Path) -> None:
    views = load_views(name)
    controller, world = round_trip(views, tmp_path)
    assert_same(controller, views.controller)
    assert_same(world, views.world)
    assert effective_data(controller) == effective_data(views.controller)


def test_the_effective_files_are_what_each_node_sees(tmp_path: Path) -> None:
    data = read_yaml(find_scenario("dual_arm_box").read_text())
    data["world"] = {"object": {"mass": 2.6}, "sensors": {"wrench_force_noise": 0.2}}
    path = tmp_path / "source" / "mass_mismatch.yaml"
    path.parent.mkdir()
    path.write_text(dump_yaml(data))
    overrides = ("controller.estimator=fd1", "world.grasps.left.damping=[1, 1, 1, 0.1, 0.1, 0.1]")
    views = load_views(path, overrides)
    files = write_effective(views, tmp_path / "run")
    assert files.controller == tmp_path / "run" / "dual_arm_box.controller.yaml"
    assert files.world == tmp_path / "run" / "dual_arm_box.world.yaml"
    controller, world = load_scenario(files.controller), load_scenario(files.world)
    assert_same(controller, views.controller)
    assert_same(world, views.world)
    assert (controller.object.mass, world.object.mass) == (2.0, 2.6)
    assert (controller.controller.estimator, world.controller.estimator) == ("fd1", "fd1")
    assert (controller.grasps[0].damping[0], world.grasps[0].damping[0]) == (10.0, 1.0)
    file_noise = load_scenario("dual_arm_box").sensors.wrench_force_noise
    assert (controller.sensors.wrench_force_noise, world.sensors.wrench_force_noise) == (
        file_noise,
        0.2,
    )
    # An effective file is a scenario file: its own views are itself.
    assert_same(load_views(files.world).world, world)
    header = files.world.read_text().splitlines()[:4]
    assert header[0].startswith("# The effective world scenario (sim_node's world)")
    assert header[1] == f"# from {path.resolve()}, its world: section merged in"
    assert header[2:] == [f"#   --set {o}" for o in overrides]


def test_relative_urdfs_are_written_absolute(tmp_path: Path) -> None:
    """paper_1dof with its URDF next to the scenario file, the effective file elsewhere."""
    source = find_scenario("paper_1dof")
    data = read_yaml(source.read_text())
    urdf = resolve_resource(data["arms"][0]["urdf"], source.parent)
    (tmp_path / "scenario" / "robots").mkdir(parents=True)
    shutil.copy(urdf, tmp_path / "scenario" / "robots" / "arm.urdf")
    data["arms"][0]["urdf"] = "robots/arm.urdf"
    path = tmp_path / "scenario" / "local.yaml"
    path.write_text(dump_yaml(data))
    views = load_views(path)
    controller, world = round_trip(views, tmp_path / "elsewhere")
    expected = (tmp_path / "scenario" / "robots" / "arm.urdf").resolve()
    assert controller.arms[0].urdf == world.arms[0].urdf == expected
    assert_same(controller, views.controller)
    assert effective_data(views.controller)["arms"][0]["urdf"] == str(expected)
    # Resource references that resolve anywhere are kept.
    kept = effective_data(load_scenario("dual_arm_box"))["arms"][0]["urdf"]
    assert kept == "pybullet_data://kuka_iiwa/model.urdf"


def test_strings_that_read_as_numbers_stay_strings(tmp_path: Path) -> None:
    views = load_views("paper_1dof", ["description='1e5'", "name='2.0e4'"])
    controller, _ = round_trip(views, tmp_path)
    assert (controller.description, controller.name) == ("1e5", "2.0e4")


def test_the_effective_yaml_reads_back_to_the_same_mapping() -> None:
    scenario = load_scenario("dual_arm_box", ["object.mass=2.6"])
    text = effective_yaml(scenario)
    assert text.startswith("# The effective controller scenario (mic_node's model)")
    assert read_yaml(text) == effective_data(scenario)
    assert read_yaml(text)["object"]["mass"] == 2.6
