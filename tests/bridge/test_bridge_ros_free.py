"""The rules of mic_sim_bridge.rules import with rclpy and every message package made
unimportable: no rule of the bridge can hide in a second ROS file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

MODULES = [
    f"mic_sim_bridge.rules.{p.stem}"
    for p in sorted(
        (Path(__file__).parents[2] / "src/mic_sim_bridge/mic_sim_bridge/rules").glob("*.py")
    )
    if p.stem != "__init__"
]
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


def test_every_rules_module_is_listed() -> None:
    assert {m.rsplit(".", 1)[1] for m in MODULES} >= {
        "bridge_config",
        "command_intake",
        "loops",
        "run_timing",
    }


@pytest.mark.parametrize("module", MODULES)
def test_the_bridge_rule_imports_without_ros(module: str) -> None:
    program = PROGRAM.format(blocked=BLOCKED, module=module)
    result = subprocess.run(
        [sys.executable, "-c", program], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, f"{module}: {result.stderr.strip().splitlines()[-1:]}"
