"""Random layouts: seeded, inside the map, far enough apart, and used by the sweep."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from compose.run.layout import random_layout
from compose.study.sweep import Grid, run_sweep
from protocol.errors import ScenarioError
from protocol.scenario import Scenario


@pytest.mark.parametrize("seed", range(50))
def test_start_and_goal_inside_and_apart(seed: int) -> None:
    placed = random_layout(Scenario(), seed, 8.0)
    start, (goal,) = placed["ugv.start"], placed["waypoints"]
    assert math.dist(start, goal) >= 8.0
    assert all(0.0 <= c <= 10.0 for c in (*start, *goal))


def test_same_seed_same_layout_other_seed_other_layout() -> None:
    assert random_layout(Scenario(), 4, 8.0) == random_layout(Scenario(), 4, 8.0)
    assert random_layout(Scenario(), 4, 8.0) != random_layout(Scenario(), 5, 8.0)


def test_longer_than_the_diagonal_is_refused() -> None:
    with pytest.raises(ScenarioError, match="longer than the map's diagonal"):
        random_layout(Scenario(), 0, 15.0)


def test_sweep_runs_each_trial_on_its_own_leg(tmp_path: Path) -> None:
    grid = Grid((("planner.name", ("straight",)),))
    rows = run_sweep(Scenario(), grid, 3, tmp_path, workers=1, layout=8.0)
    # straight drives the leg: its length is the drawn start-goal distance, less the tolerance
    for row in rows:
        placed = random_layout(Scenario(), int(row["seed"]), 8.0)
        leg = math.dist(placed["ugv.start"], placed["waypoints"][0])
        if row["outcome"] == "success":
            assert float(row["path_length"]) == pytest.approx(leg, abs=0.45)
    assert len({row["path_length"] for row in rows}) == 3
