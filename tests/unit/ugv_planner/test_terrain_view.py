"""The paper planner's terrain guard: a heading into terrain is turned clear of it."""

from __future__ import annotations

import math

from protocol.terrain import TerrainItem, TerrainMap
from ugv_planner.terrain_view import GUARD_LOOKAHEAD, TerrainView, steer_clear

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
