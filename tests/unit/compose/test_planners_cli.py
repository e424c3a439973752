"""``cosim planners`` and the example plug-in (examples/my_planner) run without installing
it: the listing shows every planner with what it declares and its params' defaults and
docstrings, and the example's class runs a seeded episode by its ``module:Class`` path."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from compose.cli.main import main as cosim
from compose.cli.planners import describe, param_rows
from compose.run.inprocess import run_episode
from protocol.scenario import Scenario, with_overrides
from ugv_planner.registry import BUILTIN, capabilities_of, find_planner
from ugv_planner.sampling import SamplingParams

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "my_planner" / "my_planner"


def test_lists_every_builtin_and_the_oracle_with_its_capabilities(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert cosim(["planners", "--brief"]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert set(BUILTIN) | {"oracle"} <= set(lines)
    assert "[capabilities: privileged, solvable, terrain]" in lines["oracle"]
    assert "compose.study.oracle:OraclePlanner" in lines["oracle"]
    assert "[capabilities: terrain]" in lines["paper"]
    assert "[capabilities: none]" in lines["straight"]


def test_shows_params_defaults_and_docstrings(capsys: pytest.CaptureFixture[str]) -> None:
    assert cosim(["planners", "paper", "sampling"]) == 0
    out = capsys.readouterr().out
    assert "planner.params.critical_radius (float | Literal['auto']) = 3.0" in out
    assert "r_ca (m): obstacles farther than this" in out
    assert "planner.params.rover.margin (float) = 0.35" in out
    assert "planner.params.margin (float) = 0.2" in out
    assert "StraightPlanner" not in out


def test_nested_tables_are_listed_by_their_dotted_keys() -> None:
    keys = [row[0] for row in param_rows(SamplingParams)]
    assert {"rover", "rover.margin", "rover.branches", "branches"} <= set(keys)
    assert not [k for k in keys if k.startswith("rover_")]


def test_a_planner_without_params_says_so() -> None:
    assert describe("straight")[-1] == "    [planner.params]: none"


def test_an_unknown_name_is_exit_2_and_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert cosim(["planners", "nosuch"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert "'nosuch': unknown planner" in err


def test_help_names_the_entry_point_group(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        cosim(["planners", "--help"])
    assert info.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "uav_ugv_cosim.planners" in out
    assert "--set planner.params.KEY=V" in out


def test_the_example_plugin_runs_an_episode_uninstalled(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = importlib.util.spec_from_file_location("my_planner", EXAMPLE / "__init__.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "my_planner", module)
    spec.loader.exec_module(module)
    name = "my_planner:PotentialFieldPlanner"
    cls = find_planner(name)
    assert cls is module.PotentialFieldPlanner
    assert capabilities_of(cls) == frozenset()
    scenario = with_overrides(Scenario(seed=3), {"planner.name": name,
                                                 "planner.params.influence": 1.2})
    first, second = run_episode(scenario, record=True), run_episode(scenario, record=True)
    assert first.outcome in ("success", "collision", "timeout")
    assert first.recording is not None
    assert second.recording is not None
    assert first.recording.plans == second.recording.plans
    assert {p.case for p in first.recording.plans} == {0}
    assert any(p.most_critical_obstacle >= 0 for p in first.recording.plans)


def test_the_extending_page_shows_the_example_as_it_is() -> None:
    page = (EXAMPLE.parents[2] / "docs" / "extending" / "planners.md").read_text()
    block = page.split("```python\n", 1)[1].split("```", 1)[0]
    assert block == (EXAMPLE / "__init__.py").read_text()
