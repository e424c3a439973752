"""Waypoint sequencing along the global path (Sec. II: "The robot needs to follow these
waypoints sequentially. For each travel from one waypoint to another, our proposed local
path planning algorithm is used.").

The rule is the world's (``UgvConfig.goal_tolerance``): the current waypoint is reached
when the robot's centre is within the tolerance (distance <= tolerance). The index then
advances by one per frame; the last waypoint is the goal, where the robot stops.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ugv_planner.geometry import Vec

__all__ = ["advance_waypoint", "at_goal"]


def advance_waypoint(index: int, position: Vec, waypoints: Sequence[Vec],
                     tolerance: float) -> int:
    """The waypoint index for this frame: one past ``index`` when its waypoint is reached
    (and it is not the goal), else ``index``."""
    last = len(waypoints) - 1
    if index < last and math.dist(position, waypoints[index]) <= tolerance:
        return index + 1
    return min(index, last)


def at_goal(index: int, position: Vec, waypoints: Sequence[Vec], tolerance: float) -> bool:
    """True when ``index`` is the goal (last waypoint) and the robot is within tolerance of it."""
    return index >= len(waypoints) - 1 and math.dist(position, waypoints[-1]) <= tolerance
