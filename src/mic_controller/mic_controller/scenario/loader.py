"""Loading a scenario file: found (:mod:`mic_controller.scenario.files`), read as YAML with
1.2-style floats, parsed and validated (:mod:`mic_controller.scenario.parse`). Every problem
is one :class:`~mic_controller.scenario.keys.ScenarioError` line.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from mic_controller.scenario.files import find_scenario
from mic_controller.scenario.keys import ScenarioError
from mic_controller.scenario.parse import parse_scenario
from mic_controller.scenario.schema import Scenario


class _Loader(yaml.SafeLoader):
    """YAML 1.2 floats: PyYAML (YAML 1.1) reads ``2.0e4`` (no exponent sign) as a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def read_yaml(text: str) -> Any:
    """Parse YAML with 1.2-style floats (``1e5`` is a number)."""
    return yaml.load(text, Loader=_Loader)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read, parse and validate a scenario file; raises :class:`ScenarioError` naming the problem."""
    path = find_scenario(str(name_or_path))
    try:
        data = read_yaml(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise ScenarioError(
            f"{path.name}:{where} not valid YAML: {getattr(exc, 'problem', exc)}"
        ) from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    return parse_scenario(data, path.resolve())
