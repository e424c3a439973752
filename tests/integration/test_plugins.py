"""The example plug-in package as a user installs it: ``pip install -e examples/my_planner``,
found by its entry point, run in ``cosim sweep`` and inside the ``ugv-planner`` process
(``cosim up``), with the same outcome as in-process; the oracle is refused there."""

from __future__ import annotations

import csv
import importlib
import os
import subprocess
import sys
from collections.abc import Iterator
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pytest

from compose.run.inprocess import run_episode
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"
EXAMPLE = ROOT / "examples" / "my_planner"
COSIM = [sys.executable, "-m", "compose"]


@pytest.fixture(scope="module")
def installed() -> Iterator[None]:
    """Install the example the way its README says, unless it already is; either way the
    entry point loads this checkout's example (first on the path, here and in the
    processes started), not a copy installed from another checkout."""
    if not any(ep.name == "potential" for ep in entry_points(group="uav_ugv_cosim.planners")):
        done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "-e",
                               str(EXAMPLE)], capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout + done.stderr
    sys.path.insert(0, str(EXAMPLE))
    importlib.invalidate_caches()
    sys.modules.pop("my_planner", None)
    before = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(EXAMPLE), before) if p)
    yield
    sys.path.remove(str(EXAMPLE))
    if before is None:
        os.environ.pop("PYTHONPATH")
    else:
        os.environ["PYTHONPATH"] = before


def _cosim(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*COSIM, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def test_example_runs_in_a_sweep_next_to_the_paper(installed: None, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    done = _cosim("sweep", str(PAPER), "--obstacles", "3", "--set",
                  "planner.name=paper,potential", "--trials", "4", "--workers", "1",
                  "--no-progress", "--out", str(out))
    assert done.returncode == 0, done.stderr
    with (out / "episodes.csv").open() as f:
        names = [row["planner.name"] for row in csv.DictReader(f)]
    assert names.count("potential") == 4
    assert names.count("paper") == 4


def test_example_runs_in_the_planner_process_as_in_process(installed: None,
                                                           tmp_path: Path) -> None:
    scenario = with_overrides(load_scenario(PAPER), {"planner.name": "potential",
                                                     "obstacles.count": 2, "seed": 5})
    expected = run_episode(scenario).outcome
    done = _cosim("up", str(PAPER), "--quiet", "--seed", "5", "--set", "obstacles.count=2",
                  "--set", 'planner.name="potential"', "--log-dir", str(tmp_path))
    codes = {"success": 0, "collision": 3, "timeout": 4}
    assert done.returncode == codes[expected], done.stdout + done.stderr
    planner_log = next(tmp_path.rglob("ugv_planner*.log")).read_text()
    assert "planning (potential" in planner_log



def test_cosim_up_refuses_the_oracle_in_one_line(tmp_path: Path) -> None:
    done = _cosim("up", str(PAPER), "--quiet", "--set", 'planner.name="oracle"',
                  "--log-dir", str(tmp_path), timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0
    assert "'oracle' sees the future of the world: it runs only in-process" in done.stderr


def test_planner_process_refuses_the_oracle(cosim: Any) -> None:
    scenario = cosim.scenario_file(with_overrides(load_scenario(PAPER),
                                                  {"planner.name": "oracle"}))
    planner = cosim.planner(scenario)
    assert planner.popen.wait(60) == 2
    assert "'oracle' sees the future of the world" in planner.log()
