"""``--set KEY=VALUE`` overrides: parsed as YAML the way the loader reads files, applied to the
file as loaded before validation (``world.`` keys to the world view only), in order, and
refused with one line naming the key as written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mic_controller.scenario import (
    Override,
    ScenarioError,
    dump_yaml,
    find_scenario,
    load_scenario,
    load_views,
    parse_override,
    read_views,
    read_yaml,
)
from mic_controller.scenario.overrides import plain


@pytest.mark.parametrize(
    ("text", "path", "value"),
    [
        ("world.object.mass=2.6", ("world", "object", "mass"), 2.6),
        (
            "controller.object_gains.k_p=[400,400,400,5,5,5]",
            ("controller", "object_gains", "k_p"),
            [400, 400, 400, 5, 5, 5],
        ),
        ("controller.estimator=fd1", ("controller", "estimator"), "fd1"),
        ("grasps.left.rigid=true", ("grasps", "left", "rigid"), True),
        ("obstacle.stiffness=2.0e4", ("obstacle", "stiffness"), 2.0e4),  # YAML 1.2: a number
        ("obstacle.stiffness=1e5", ("obstacle", "stiffness"), 1e5),
        ("object={mass: 2.6}", ("object",), {"mass": 2.6}),
        ("description=a=b", ("description",), "a=b"),
        (" object . mass = 3 ", ("object", "mass"), 3),
        ("arms.0.initial_q=[0.1]", ("arms", "0", "initial_q"), [0.1]),
        ("controller.estimator_filter_hz=", ("controller", "estimator_filter_hz"), None),
    ],
)
def test_an_override_is_a_dotted_key_and_a_yaml_value(
    text: str, path: tuple[str, ...], value: Any
) -> None:
    override = parse_override(text)
    assert override == (path, value)
    assert type(override.value) is type(value)
    assert override.key == ".".join(path)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("nothing", "--set nothing: expected KEY=VALUE (such as world.object.mass=2.6)"),
        ("=2.6", "--set =2.6: expected KEY=VALUE (such as world.object.mass=2.6)"),
        ("world..mass=2.6", "--set world..mass: a dotted key has no empty parts"),
        ("object.mass.=2.6", "--set object.mass.: a dotted key has no empty parts"),
        ("object.size=[1, 2", "--set object.size: value not valid YAML: "),
        ("name=a: b: c", "--set name: value not valid YAML: "),
    ],
)
def test_a_malformed_override_is_one_line(text: str, expected: str) -> None:
    with pytest.raises(ScenarioError) as caught:
        parse_override(text)
    assert str(caught.value).startswith(expected)
    assert "\n" not in str(caught.value)


def test_the_flag_is_named_as_the_caller_calls_it() -> None:
    with pytest.raises(ScenarioError, match=r"^-p set nothing: expected KEY=VALUE"):
        parse_override("nothing", flag="-p set")


def test_a_key_without_world_changes_both_views() -> None:
    views = load_views("dual_arm_box", ["object.mass=3.0", "controller.estimator=fd1"])
    assert (views.controller.object.mass, views.world.object.mass) == (3.0, 3.0)
    assert views.controller.controller.estimator == "fd1"
    assert views.overrides[0] == (("object", "mass"), 3.0)


def test_a_world_key_changes_the_world_view_only() -> None:
    views = load_views("dual_arm_box", ["world.object.mass=2.6"])
    assert (views.controller.object.mass, views.world.object.mass) == (2.0, 2.6)
    assert load_scenario("dual_arm_box", ["world.object.mass=2.6"]).object.mass == 2.0
    assert load_scenario("dual_arm_box", ["world.object.mass=2.6"], "world").object.mass == 2.6


def test_the_files_world_section_still_wins_over_a_set_without_world(tmp_path: Path) -> None:
    data = read_yaml(find_scenario("dual_arm_box").read_text())
    data["world"] = {"object": {"mass": 2.6}}
    path = tmp_path / "with_world.yaml"
    path.write_text(dump_yaml(data))
    views = load_views(path, ["object.mass=3.0"])  # edits the file's object.mass
    assert (views.controller.object.mass, views.world.object.mass) == (3.0, 2.6)
    views = load_views(path, ["world.object.mass=2.8"])  # edits its world: section
    assert (views.controller.object.mass, views.world.object.mass) == (2.0, 2.8)


def test_overrides_apply_in_order() -> None:
    views = load_views(
        "dual_arm_box",
        ["object.mass=3.0", "world.object.mass=2.6", "object.mass=4.0", "world.object.mass=2.7"],
    )
    assert (views.controller.object.mass, views.world.object.mass) == (4.0, 2.7)


def test_a_mapping_value_merges_key_by_key() -> None:
    k_p = [400.0, 400.0, 400.0, 5.0, 5.0, 5.0]
    gains = load_scenario("dual_arm_box", [f"controller.object_gains={{k_p: {k_p}}}"])
    object_gains = gains.controller.object_gains
    np.testing.assert_array_equal(object_gains.k_p, k_p)
    np.testing.assert_array_equal(object_gains.m_des, [4.0, 4.0, 4.0, 0.05, 0.05, 0.05])


@pytest.mark.parametrize("key", ["arms.right.initial_q", "arms.1.initial_q"])
def test_an_arm_is_addressed_by_name_or_index(key: str) -> None:
    q = [0.2, 0.415101, 0.0, -1.663007, 0.0, -0.507312, 0.0]
    scenario = load_scenario("dual_arm_box", [f"{key}={q}"])
    np.testing.assert_array_equal(scenario.arm("right").initial_q, q)
    assert scenario.arm("left").initial_q[0] == 0.0


@pytest.mark.parametrize("key", ["grasps.left.damping", "grasps.0.damping"])
def test_a_grasp_is_addressed_by_arm_or_index(key: str) -> None:
    scenario = load_scenario("dual_arm_box", [f"{key}=[1,2,3,4,5,6]"])
    np.testing.assert_array_equal(scenario.grasp_for("left").damping, [1, 2, 3, 4, 5, 6])
    assert scenario.grasp_for("right").damping[0] == 10.0


def test_an_entry_of_a_leaf_list_is_addressed_by_index() -> None:
    scenario = load_scenario("paper_1dof", ["arms.arm.initial_q.0=-0.3"])
    np.testing.assert_array_equal(scenario.arms[0].initial_q, [-0.3])


def test_overrides_given_parsed() -> None:
    scenario = load_scenario("paper_1dof", [Override(("object", "mass"), 12.0)])
    assert scenario.object.mass == 12.0


def test_the_views_share_no_value() -> None:
    """A list a --set gives both views, then changed in the world's: the controller's keeps it."""
    q = [0.0, 0.415101, 0.0, -1.663007, 0.0, -0.507312, 0.0]
    raw = read_views(
        "dual_arm_box", [f"arms.left.initial_q={q}", "world.arms.left.initial_q.0=0.5"]
    )
    assert raw.controller["arms"][0]["initial_q"] == q
    assert raw.world["arms"][0]["initial_q"] == [0.5, *q[1:]]


def test_overrides_do_not_change_the_file() -> None:
    path = find_scenario("dual_arm_box")
    text = path.read_text()
    read_views(path, ["object.mass=3.0", "world.object.mass=2.6"])
    assert path.read_text() == text
    assert plain(read_views(path).controller) == read_yaml(text)


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        (
            "controller.estimator=magic",
            "--set controller.estimator: must be one of exact, fd1, fd2, fd3, desired, "
            "commanded, observer, got 'magic'",
        ),
        ("controller.law=7", "--set controller.law: expected a non-empty string, got 7"),
        ("object.mass=-1", "--set object.mass: must be > 0, got -1"),
        ("object.mass=[2.6]", "--set object.mass: expected a number, got [2.6]"),
        ("world.object.mass=heavy", "--set world.object.mass: expected a number, got 'heavy'"),
        (
            "controller.object_gains.k_p=[400,400]",
            "--set controller.object_gains.k_p: expected 6 numbers, got 2",
        ),
        ("objekt.mass=2.6", "--set objekt.mass: unknown key objekt"),
        ("world.objekt.mass=2.6", "--set world.objekt.mass: unknown key objekt"),
        ("object.mazz=2.6", "--set object.mazz: unknown key mazz"),
        ("controller.object_gains={k_q: 1}", "--set controller.object_gains.k_q: unknown key k_q"),
        (
            "arms.middle.initial_q=[0]",
            "--set arms.middle.initial_q: unknown list item middle "
            "(items: left, right, or an index from 0 to 1)",
        ),
        (
            "world.grasps.2.damping=[0]",
            "--set world.grasps.2.damping: unknown list item 2 "
            "(items: left, right, or an index from 0 to 1)",
        ),
        (
            "object.mass.value=2",
            "--set object.mass.value: object.mass is a number, which has no key value",
        ),
        ("name.x=2", "--set name.x: name is a string, which has no key x"),
        ("object=2.6", "--set object: expected a mapping, got float"),
        ("world=2.6", "--set world: expected a mapping, got float"),
        (
            "world.controller.estimator=fd1",
            "--set world.controller.estimator: the simulator does not read controller "
            "(set it without world.)",
        ),
        ("controller.estimator_filter_hz=", "--set controller.estimator_filter_hz: missing value"),
    ],
)
def test_a_bad_override_is_refused_naming_its_key(override: str, expected: str) -> None:
    with pytest.raises(ScenarioError) as caught:
        load_views("dual_arm_box", [override])
    assert str(caught.value) == f"dual_arm_box.yaml: {expected}"


def test_a_bad_override_stops_the_view_it_changes_only() -> None:
    assert load_scenario("dual_arm_box", ["world.object.mass=-1"]).object.mass == 2.0
    with pytest.raises(ScenarioError, match=r"--set world\.object\.mass: must be > 0"):
        load_scenario("dual_arm_box", ["world.object.mass=-1"], view="world")
