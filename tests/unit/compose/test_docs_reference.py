"""The site's generated references cover the code they are generated from: every scenario
key, every cosim subcommand, every exit status."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from types import ModuleType
from typing import Any

from compose.cli.main import COMMANDS
from protocol.errors import ExitCode
from protocol.scenario import Scenario, to_dict

HOOK = Path(__file__).resolve().parents[3] / "docs" / "_hooks" / "reference.py"


def _hook() -> ModuleType:
    spec = importlib.util.spec_from_file_location("docs_reference_hook", HOOK)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _leaves(data: dict[str, Any], prefix: str = "") -> list[str]:
    keys = []
    for key, value in data.items():
        dotted = f"{prefix}.{key}" if prefix else key
        is_section = isinstance(value, dict) and key != "params"
        keys += _leaves(value, dotted) if is_section else [dotted]
    return keys


def test_the_scenario_reference_has_a_row_for_every_key() -> None:
    page = _hook().scenario_reference()
    rows = set(re.findall(r"^\| `([^`]+)` \|", page, re.MULTILINE))
    keys = set(_leaves(to_dict(Scenario())))
    assert keys - rows == set()
    assert "| `map.dt` | `float` | `0.1` | Frame period (s), the paper's Δt. |" in page


def test_the_command_reference_has_every_subcommand_and_exit_status() -> None:
    page = _hook().cli_reference()
    assert set(re.findall(r"^### cosim (\S+)$", page, re.MULTILINE)) == set(COMMANDS)
    for code in ExitCode:
        assert f"| {code.value} | `{code.name}` |" in page
    for process in ("world-sim", "uav-observer", "ugv-planner", "cosim-router"):
        assert f"### {process}\n\n```text\nusage: {process}" in page
