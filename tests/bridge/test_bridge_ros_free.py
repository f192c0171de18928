"""The rules of mic_sim_bridge.rules import with rclpy and every message package made
unimportable: no rule of the bridge can hide in a second ROS file."""

from __future__ import annotations

import pytest

from helpers.ros_free import package_modules, ros_import_error

MODULES = package_modules("mic_sim_bridge.rules", "src/mic_sim_bridge/mic_sim_bridge/rules")


def test_every_rules_module_is_listed() -> None:
    assert {m.rsplit(".", 1)[1] for m in MODULES} >= {
        "bridge_config",
        "command_intake",
        "loops",
        "run_timing",
    }


@pytest.mark.parametrize("module", MODULES)
def test_the_bridge_rule_imports_without_ros(module: str) -> None:
    error = ros_import_error(module)
    assert error is None, f"{module}: {error}"
