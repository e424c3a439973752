"""orca, vo and the oracle on a terrain map: a wall across the straight line to the goal;
sampling at a bend of its path.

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


BEND = WALL.replace("[[terrain.walls]]\npoints = [[6.0, 3.0], [6.0, 7.0]]\nthickness = 0.4",
                    """[[terrain.polygons]]
points = [[5.55, 3.0], [7.0, 3.0], [7.0, 7.0], [5.55, 7.0]]

[[terrain.polygons]]
points = [[3.0, 3.0], [5.55, 3.0], [5.55, 4.45], [3.0, 4.45]]""").replace(
    "waypoints = [[10.0, 5.0]]", "waypoints = [[5.0, 5.0], [5.0, 9.0]]")


def test_sampling_drives_into_a_bend_whose_straight_run_past_the_waypoint_enters_terrain(
) -> None:
    """0.3 m short of a waypoint where the path turns, every straight rollout through it
    runs into the wall 0.3 m beyond: charged for that, standing still was cheaper and
    the robot stalled there for good. Past its waypoint a rollout is not charged."""
    from protocol.messages import TrackList, VehicleState
    from ugv_planner.registry import make_planner_on
    from world_sim.world import World

    scenario = with_overrides(parse_scenario(BEND), {"planner.name": "sampling"})
    planner = make_planner_on(scenario, World(scenario).terrain_map, privileged=True)
    tracks = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), source_tick=0, source_t=0.0)
    command = planner.plan(tracks, VehicleState(x=4.7, y=5.0), 0, 0.0)[0]
    assert command.vx > 0.5 * scenario.planner.speed  # on, straight at the waypoint
    assert command.vy == 0.0
    result = run_episode(scenario)
    assert (result.outcome, result.terrain_id) == ("success", "")


GAP = WALL.replace("[[terrain.walls]]\npoints = [[6.0, 3.0], [6.0, 7.0]]\nthickness = 0.4",
                   """[[terrain.polygons]]
points = [[3.0, 5.4], [4.72, 5.4], [4.72, 8.0], [3.0, 8.0]]

[[terrain.polygons]]
points = [[5.3, 5.4], [7.0, 5.4], [7.0, 8.0], [5.3, 8.0]]""").replace(
    "waypoints = [[10.0, 5.0]]", "waypoints = [[5.0, 5.0], [5.0, 9.1]]").replace(
    "start = [2.0, 5.0]", "start = [2.02, 5.0]")
"""A path that turns at (5, 5) into a gap whose leg clears the items by 1 and 3 cm beyond
the sampling planner's clearance, as a widest path on the drone's map can."""


def test_sampling_keeps_a_bend_waypoint_until_the_straight_line_on_is_open() -> None:
    """0.18 m short of the bend, within the goal tolerance, the straight line on to the next
    waypoint cuts the grown corner of the left item: aimed at the next waypoint, every
    rollout into the gap entered terrain, standing still scored best and the robot
    stood there until the timeout. It keeps the bend waypoint as its target and drives
    on to it."""
    from protocol.messages import TrackList, VehicleState
    from ugv_planner.registry import make_planner_on
    from world_sim.world import World

    scenario = with_overrides(parse_scenario(GAP), {"planner.name": "sampling"})
    planner = make_planner_on(scenario, World(scenario).terrain_map, privileged=True)
    tracks = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), source_tick=0, source_t=0.0)
    speed = scenario.planner.speed
    command, state = planner.plan(tracks, VehicleState(x=4.82, y=5.0, vx=speed), 0, 0.0)
    assert state.waypoint_index == 0  # still the bend
    assert command.vx > 0.5 * speed  # on, straight at it
    assert command.vy == 0.0
    result = run_episode(scenario)
    assert (result.outcome, result.terrain_id) == ("success", "")
