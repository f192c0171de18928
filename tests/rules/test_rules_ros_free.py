"""The rules of mic_controller.rules (and the parameter specs) import with rclpy and every message package made
unimportable: no rule can hide in a second ROS file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

MODULES = [
    f"mic_controller.rules.{p.stem}"
    for p in (Path(__file__).parents[2] / "src/mic_controller/mic_controller/rules").glob("*.py")
    if p.stem != "__init__"
] + ["mic_controller.parameters"]
BLOCKED = (
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "std_msgs",
    "geometry_msgs",
    "sensor_msgs",
    "nav_msgs",
    "rosgraph_msgs",
    "mic_msgs",
)
PROGRAM = """
import importlib.abc, sys
BLOCKED = {blocked!r}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{{name}} is blocked in this test")
sys.meta_path.insert(0, Block())
import {module}
loaded = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
assert not loaded, loaded
"""


@pytest.mark.parametrize("module", MODULES)
def test_the_rule_imports_without_ros(module: str) -> None:
    program = PROGRAM.format(blocked=BLOCKED, module=module)
    result = subprocess.run(
        [sys.executable, "-c", program], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, f"{module}: {result.stderr.strip().splitlines()[-1:]}"
