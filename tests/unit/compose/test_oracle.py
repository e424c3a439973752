"""The oracle: a collision-free space-time path when one exists (checked by the world
itself), the kinematic and the rover model, unsolvable episodes reported, privileged."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from compose.run.inprocess import run_episode
from compose.study.oracle import OracleParams, search_path
from compose.study.sweep import Grid, run_sweep
from protocol.errors import ScenarioError
from protocol.scenario import Scenario, load_scenario, with_overrides
from ugv_planner.registry import make_planner

ROOT = Path(__file__).resolve().parents[3]
ORACLE = with_overrides(Scenario(), {"planner.name": "oracle", "obstacles.count": 10})


def test_empty_world_path_is_about_straight() -> None:
    path = search_path(with_overrides(ORACLE, {"obstacles.count": 0}), OracleParams())
    assert path is not None
    fastest = math.ceil((math.dist((0, 0), (10, 10)) - 0.2) / (2.0 * 0.1))
    assert fastest <= len(path) <= fastest + 3


@pytest.mark.parametrize("seed", range(6))
def test_replayed_path_is_collision_free_in_the_world(seed: int) -> None:
    r = run_episode(with_overrides(ORACLE, {"seed": seed}))
    assert r.solvable is True
    assert r.outcome == "success"
    assert r.min_separation >= 0.0


def test_rover_model_path_is_collision_free() -> None:
    rover = with_overrides(load_scenario(ROOT / "compose/scenarios/paper-rover.toml"),
                           {"planner.name": "oracle", "obstacles.count": 8, "seed": 2})
    r = run_episode(rover)
    assert (r.solvable, r.outcome) == (True, "success")


def test_no_path_within_the_budget_is_reported_unsolvable(tmp_path: Path) -> None:
    base = with_overrides(ORACLE, {"planner.params.max_expansions": 1})
    rows = run_sweep(base, Grid((("obstacles.count", (10,)),)), 2, tmp_path, workers=1)
    assert [row["solvable"] for row in rows] == ["0", "0"]


def test_paper_rows_carry_no_solvable_column(tmp_path: Path) -> None:
    rows = run_sweep(Scenario(), Grid((("obstacles.count", (2,)),)), 1, tmp_path, workers=1)
    assert "solvable" not in rows[0]


def test_refused_outside_the_in_process_runner() -> None:
    with pytest.raises(ScenarioError, match="'oracle' sees the future of the world"):
        make_planner(ORACLE)
