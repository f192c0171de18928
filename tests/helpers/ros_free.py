"""Importing a module with rclpy and every ROS message package made unimportable, in a fresh
interpreter: the check that a ROS-free module stays so (tests/rules, tests/bridge)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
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


def package_modules(package: str, folder: str) -> list[str]:
    """The modules of ``package`` (its files in ``folder``, relative to the repository)."""
    return [
        f"{package}.{p.stem}" for p in sorted((REPO / folder).glob("*.py")) if p.stem != "__init__"
    ]


def ros_import_error(module: str) -> str | None:
    """None when ``module`` imports with ROS blocked; else the last line of the error."""
    program = PROGRAM.format(blocked=BLOCKED, module=module)
    result = subprocess.run(
        [sys.executable, "-c", program], capture_output=True, text=True, check=False
    )
    if result.returncode == 0:
        return None
    lines = result.stderr.strip().splitlines()
    return lines[-1] if lines else f"exit status {result.returncode}"
