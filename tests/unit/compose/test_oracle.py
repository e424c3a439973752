"""The oracle: a collision-free space-time path when one exists (checked by the world
itself), the kinematic and the rover model, unsolvable episodes reported, privileged."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from shapely.geometry import Point

from compose.run.inprocess import run_episode
from compose.study.oracle import OracleParams, OraclePlanner, search_path
from compose.study.sweep import Grid, run_sweep
from protocol.errors import ScenarioError
from protocol.messages import TrackList, VehicleState
from protocol.scenario import Scenario, load_scenario, with_overrides
from protocol.terrain import TerrainItem, TerrainMap
from ugv_planner.global_path import inflated_terrain
from ugv_planner.registry import make_planner

ROOT = Path(__file__).resolve().parents[3]
NO_TRACKS = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), source_tick=0, source_t=0.0)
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


CUP = TerrainMap(0, 0.0, 0, (TerrainItem("cup", "wall", (2.0, 8.0, 8.0, 8.0, 8.0, 2.0), 0.2),),
                 10.0, 10.0)
"""An L of wall across the straight line to the goal, its pocket facing the start."""


def test_around_terrain_the_search_follows_the_ways_round_it() -> None:
    empty = with_overrides(ORACLE, {"obstacles.count": 0})
    blocked = inflated_terrain(CUP, empty.ugv.radius + 0.02)
    # the straight-line heuristic spends 100,000 nodes in the pocket; round it, 2,000 do
    path = search_path(empty, OracleParams(max_expansions=2_000), blocked)
    assert path is not None
    x, y = empty.ugv.start
    for vx, vy in path:
        x, y = x + vx * empty.map.dt, y + vy * empty.map.dt
        assert not blocked.contains(Point(x, y))
    assert math.dist((x, y), empty.waypoints[-1]) <= empty.ugv.goal_tolerance


def test_unsolved_it_stands_still_instead_of_driving_into_terrain() -> None:
    empty = with_overrides(ORACLE, {"obstacles.count": 0, "planner.params.max_expansions": 1})
    planner = OraclePlanner(empty, OracleParams(max_expansions=1))
    planner.see_terrain(CUP)
    command, _ = planner.plan(NO_TRACKS, VehicleState(x=0.0, y=0.0), 0, 0.0)
    assert planner.solvable is False
    assert (command.vx, command.vy) == (0.0, 0.0)


def test_the_random_layout_its_budget_ran_out_on_is_solved() -> None:
    shipped = load_scenario(ROOT / "compose/scenarios/terrain-random.toml")
    r = run_episode(with_overrides(shipped, {
        "seed": 4, "obstacles.count": 1, "terrain.random.coverage": 0.3,
        "planner.name": "oracle"}))
    assert (r.solvable, r.outcome) == (True, "success")


def test_the_walkers_future_in_blocks_is_every_frame_sampled_at_once() -> None:
    import numpy as np

    from compose.study.oracle import _Future
    from world_sim.trajectory import ObstacleField

    scenario = with_overrides(load_scenario(ROOT / "compose/scenarios/terrain-random.toml"),
                              {"obstacles.count": 6, "seed": 3})
    frames = 300
    p, _, _ = ObstacleField(scenario).sample(np.arange(frames + 1) * scenario.map.dt)
    whole = p[..., 0] + 1j * p[..., 1]
    future = _Future(ObstacleField(scenario), scenario.map.dt, frames)
    for k in (5, 0, 130, 63, 64, 299, 200):  # out of order, across block edges
        np.testing.assert_array_equal(future.rows(k), whole[k:k + 2])
