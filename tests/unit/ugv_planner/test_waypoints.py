"""Waypoint sequencing (Sec. II: the waypoints are followed one after another)."""

from __future__ import annotations

from ugv_planner.waypoints import advance_waypoint, at_goal

WAYPOINTS = [(5.0, 0.0), (5.0, 5.0), (10.0, 5.0)]


def test_advances_within_tolerance_one_per_frame() -> None:
    assert advance_waypoint(0, (4.0, 0.0), WAYPOINTS, 0.2) == 0
    assert advance_waypoint(0, (4.85, 0.1), WAYPOINTS, 0.2) == 1
    assert advance_waypoint(0, (5.0, 0.0), [(5.0, 0.0), (5.0, 0.0), (9.0, 0.0)], 0.2) == 1


def test_last_waypoint_is_the_goal() -> None:
    assert advance_waypoint(2, (10.0, 5.0), WAYPOINTS, 0.2) == 2
    assert at_goal(2, (10.1, 5.0), WAYPOINTS, 0.2)
    assert not at_goal(2, (10.3, 5.0), WAYPOINTS, 0.2)
    assert not at_goal(1, (10.0, 5.0), WAYPOINTS, 0.2)
