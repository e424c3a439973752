"""orca, vo and the oracle on a terrain map: a wall across the straight line to the goal.

Without the map each of them drives straight into the wall (no global path here), so
every test below fails on planners that ignore terrain.
"""

from __future__ import annotations

import pytest

from compose.run.inprocess import run_episode
from protocol.scenario import Scenario, parse_scenario, with_overrides
from ugv_planner.planner import Capability
from ugv_planner.registry import capabilities_of, find_planner

WALL = """
name = "wall"
seed = 1
waypoints = [[10.0, 5.0]]

[map]
width = 12.0
height = 10.0

[ugv]
start = [2.0, 5.0]

[obstacles]
count = 0

[[terrain.walls]]
points = [[6.0, 3.0], [6.0, 7.0]]
thickness = 0.4
"""


@pytest.fixture(scope="module")
def wall() -> Scenario:
    return parse_scenario(WALL)


@pytest.mark.parametrize("name", ["orca", "vo", "oracle"])
def test_local_planner_does_not_drive_into_terrain(wall: Scenario, name: str) -> None:
    result = run_episode(with_overrides(wall, {"planner.name": name}))
    assert result.terrain_id == "", result
    assert result.outcome != "collision"


def test_oracle_goes_around_the_wall(wall: Scenario) -> None:
    result = run_episode(with_overrides(wall, {"planner.name": "oracle"}))
    assert result.outcome == "success"
    assert result.path_length > 8.0 + 0.1  # longer than the straight line through the wall


def test_oracle_says_a_walled_in_goal_is_unsolvable() -> None:
    boxed = parse_scenario(WALL + """
[[terrain.walls]]
points = [[8.5, 3.5], [11.5, 3.5], [11.5, 6.5], [8.5, 6.5], [8.5, 3.5]]
thickness = 0.4

[planner]
name = "oracle"
params.max_expansions = 20000
""")
    result = run_episode(boxed)
    assert result.solvable is False
    assert not result.terrain_id  # it then stands still, never into the wall
    assert result.path_length == 0.0


@pytest.mark.parametrize("name", ["orca", "vo", "oracle"])
def test_declares_terrain(name: str) -> None:
    assert Capability.TERRAIN in capabilities_of(find_planner(name))
