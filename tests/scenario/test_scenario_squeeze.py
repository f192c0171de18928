"""Scenario files: the controller's squeeze pairs are checked when the file is read."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from mic_controller.scenario import ScenarioError, find_scenario, parse_scenario, read_yaml


def dual_arm_box() -> tuple[dict[str, Any], Path]:
    path = find_scenario("dual_arm_box")
    return read_yaml(path.read_text()), path


def test_no_squeeze_pairs_may_come_with_an_empty_force_list() -> None:
    data, path = dual_arm_box()
    data["controller"]["squeeze_pairs"] = []
    data["controller"]["squeeze_forces"] = []
    scenario = parse_scenario(data, path)
    assert scenario.controller.squeeze_pairs == [] and scenario.controller.squeeze_forces == []


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda d: d["grasps"][1].update(position=d["grasps"][0]["position"]),
            "controller.squeeze_pairs: pair [0, 1]: the grasp points of left and right coincide",
        ),
        (
            lambda d: d["controller"].update(squeeze_pairs=[[1, 1]]),
            "pair [1, 1] must join two different arms",
        ),
        (
            lambda d: d["controller"].update(squeeze_forces=[1.0, 2.0]),
            "controller.squeeze_forces: expected 1 numbers, got 2",
        ),
    ],
)
def test_an_impossible_squeeze_is_refused_naming_the_key(edit: Any, message: str) -> None:
    data, path = dual_arm_box()
    edit(data)
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_scenario(data, path)
