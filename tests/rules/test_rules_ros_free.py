"""The rules of mic_controller.rules (and the parameter specs) import with rclpy and every
message package made unimportable: no rule can hide in a second ROS file."""

from __future__ import annotations

import pytest

from helpers.ros_free import package_modules, ros_import_error

MODULES = [
    *package_modules("mic_controller.rules", "src/mic_controller/mic_controller/rules"),
    "mic_controller.parameters",
]


@pytest.mark.parametrize("module", MODULES)
def test_the_rule_imports_without_ros(module: str) -> None:
    error = ros_import_error(module)
    assert error is None, f"{module}: {error}"
