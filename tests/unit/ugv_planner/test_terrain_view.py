"""The paper planner's terrain guard: a heading into terrain is turned clear of it; the
sampling planner's waypoint follower at a bend whose straight line on is shut."""

from __future__ import annotations

import math

from protocol.messages import VehicleState
from protocol.terrain import TerrainItem, TerrainMap
from ugv_planner.terrain_view import (
    BEND_REACH,
    GUARD_LOOKAHEAD,
    TerrainFollower,
    TerrainView,
    steer_clear,
)

BODY = 0.27


def _map(*items: TerrainItem) -> TerrainMap:
    return TerrainMap(0, 0.0, 0, items, 20.0, 20.0)


WALL = TerrainItem("wall", "polygon", (5.0, 0.0, 6.0, 0.0, 6.0, 20.0, 5.0, 20.0))
"""A wall across the map at x = 5..6."""


def test_a_clear_heading_is_unchanged() -> None:
    view = TerrainView(_map(WALL), BODY)
    assert steer_clear(view, (1.0, 10.0), (2.0, 0.0)) == (2.0, 0.0)
    assert steer_clear(view, (4.5, 10.0), (-2.0, 0.0)) == (-2.0, 0.0)  # away from it


def test_a_heading_into_a_wall_slides_along_it_at_the_same_speed() -> None:
    view = TerrainView(_map(WALL), BODY)
    vx, vy = steer_clear(view, (4.5, 10.0), (2.0, 0.3))
    assert math.isclose(math.hypot(vx, vy), math.hypot(2.0, 0.3))
    assert vy > 0.0  # the side nearer the heading it was given
    end = (4.5 + GUARD_LOOKAHEAD * vx / 2.0, 10.0 + GUARD_LOOKAHEAD * vy / 2.0)
    assert end[0] < 5.0 - BODY


def test_boxed_in_it_stops() -> None:
    box = TerrainItem("ring", "polygon", (3.0, 3.0, 7.0, 3.0, 7.0, 7.0, 3.0, 7.0))
    hole = TerrainMap(0, 0.0, 0, (box,), 20.0, 20.0)
    view = TerrainView(hole, BODY)
    # inside the box's grown outline every heading runs into it
    assert steer_clear(view, (5.0, 5.0), (1.0, 1.0)) == (0.0, 0.0)


CORNER = TerrainItem("box", "polygon", (3.0, 5.4, 4.72, 5.4, 4.72, 8.0, 3.0, 8.0))
"""A box whose grown corner the straight line from (4.82, 5) to (5, 9) cuts, while the
leg from the bend (5, 5) on clears it."""
TURN = ((5.0, 5.0), (5.0, 9.0))


def _target(view: TerrainView | None, x: float, y: float = 5.0
            ) -> tuple[int, tuple[tuple[float, float], float] | None]:
    route = TerrainFollower(TURN, 0.2)
    target = route.target(VehicleState(x=x, y=y), view)
    return route.index, target


def test_a_bend_within_tolerance_is_held_while_the_line_on_is_shut() -> None:
    view = TerrainView(_map(CORNER), BODY)
    assert view.leg_open(TURN[0], TURN[1])
    assert not view.leg_open((4.82, 5.0), TURN[1])
    assert _target(view, 4.82) == (0, (TURN[0], BEND_REACH * 0.2))


def test_a_bend_is_passed_within_tolerance_where_the_line_on_is_open() -> None:
    far = TerrainItem("far", "polygon", (15.0, 15.0, 16.0, 15.0, 16.0, 16.0))
    assert _target(TerrainView(_map(far), BODY), 4.82) == (1, (TURN[1], 0.2))
    assert _target(None, 4.82) == (1, (TURN[1], 0.2))  # no terrain: as WaypointFollower


def test_a_bend_is_passed_within_reach_though_the_line_on_is_shut() -> None:
    view = TerrainView(_map(CORNER), BODY)
    x = 5.0 - 0.9 * BEND_REACH * 0.2
    assert not view.leg_open((x, 5.0), TURN[1])
    assert _target(view, x) == (1, (TURN[1], 0.2))


def test_the_goal_is_never_held() -> None:
    view = TerrainView(_map(CORNER), BODY)
    route = TerrainFollower(((5.0, 9.0),), 0.2)
    assert route.target(VehicleState(x=5.0, y=8.85), view) is None
