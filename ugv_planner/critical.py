"""Determination of the most critical obstacle (Sec. II-A 1, docs/paper.md "1) The most critical
obstacle").

Four steps: (1) in the critical area with four stored observations, (2) approaching the
robot, (3) approaching the path, (4) the nearest of those.

Ambiguities, resolved as docs/paper.md says:

- Step 2, ``approach = "intended"`` (default): approach is judged against the robot's
  intended motion, speed V towards its current waypoint, i.e. the relative velocity
  d r / dt = (p_o - p_r)·(v_o - v_intended) / r < 0. ``"literal"``: r(t0+3Δt) - r(t0+2Δt) < 0,
  which includes the robot's own last move.
- Step 3: the path is the segment robot -> current waypoint (not the intermediate
  target, so that holding a detour does not make the obstacle look harmless). An
  obstacle approaches the path when its distance to the segment is already below
  r_osz or decreasing: ``"intended"`` differentiates the distance with the obstacle's
  velocity (the robot end of the segment moves with the intended velocity),
  ``"literal"`` compares the distances at the last two frames to the paths of those frames.
- The obstacle velocity: ``track_input = "state"`` takes the track's (filtered) velocity;
  ``"measured"`` uses positions only (the pure paper): the difference of the last two,
  and those positions are the tracks' raw detections (``Track.measurement``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from ugv_planner.geometry import Vec, point_segment_distance, segment_parameter

if TYPE_CHECKING:
    from ugv_planner.memory import Observation
    from ugv_planner.paper_params import PaperParams

__all__ = [
    "OBSERVATIONS_NEEDED",
    "RobotPath",
    "distance_to_path",
    "in_critical_area",
    "is_approaching",
    "is_approaching_path",
    "is_static",
    "make_path",
    "most_critical_obstacle",
    "obstacle_velocity",
    "path_distance_rate",
    "safe_zone_radius",
]

History = tuple["Observation", ...]

OBSERVATIONS_NEEDED = 4
"""Sec. II-A 1: the steps start "once the last four positions are stored"."""


@dataclass(frozen=True, slots=True)
class RobotPath:
    """The path of Sec. II-A 1 step 3 and the robot's intended motion along it."""

    robot: Vec
    """Robot centre now (m)."""
    target: Vec
    """Current waypoint (m)."""
    length: float
    """|target - robot| (m)."""
    direction: Vec
    """Unit vector robot -> target; (0, 0) when the robot is on the target."""
    speed: float
    """Cruise speed V (m/s)."""

    @property
    def intended_velocity(self) -> Vec:
        """Speed V towards the target (m/s)."""
        return (self.speed * self.direction[0], self.speed * self.direction[1])


def make_path(robot: Vec, target: Vec, speed: float) -> RobotPath:
    """The path from ``robot`` to ``target`` travelled at ``speed``."""
    dx, dy = target[0] - robot[0], target[1] - robot[1]
    length = math.hypot(dx, dy)
    direction = (dx / length, dy / length) if length > 0.0 else (0.0, 0.0)
    return RobotPath(robot, target, length, direction, speed)


def in_critical_area(r: float, critical_radius: float, obstacle_radius: float) -> bool:
    """Step 1: the obstacle is in the critical area when r <= r_ca - r_obstacle."""
    return r <= critical_radius - obstacle_radius


def safe_zone_radius(obstacle_radius: float, safe_zone_distance: float) -> float:
    """r_osz = r_obstacle + d_sz (Sec. II-A)."""
    return obstacle_radius + safe_zone_distance


def obstacle_velocity(history: History, track_input: Literal["state", "measured"]) -> Vec:
    """The obstacle's velocity (m/s): the track's, or the last two positions' difference."""
    last = history[-1]
    if track_input == "state" or len(history) < 2:
        return (last.vx, last.vy)
    prev = history[-2]
    dt = last.t - prev.t
    return ((last.x - prev.x) / dt, (last.y - prev.y) / dt)


def is_approaching(history: History, path: RobotPath,
                   approach: Literal["intended", "literal"], velocity: Vec) -> bool:
    """Step 2: the distance between robot and obstacle decreases."""
    last = history[-1]
    if approach == "literal":
        return last.r - history[-2].r < 0.0
    vx, vy = path.intended_velocity
    # d r / dt ∝ (p_o - p_r)·(v_o - v_intended)
    rate = (last.x - path.robot[0]) * (velocity[0] - vx) + (last.y - path.robot[1]) * (
        velocity[1] - vy)
    return rate < 0.0


def distance_to_path(point: Vec, path: RobotPath) -> float:
    """Shortest distance from ``point`` to the segment robot -> target (m)."""
    return point_segment_distance(point, path.robot, path.target)


def path_distance_rate(point: Vec, velocity: Vec, path: RobotPath) -> float:
    """d/dt of the distance to the path (m/s), the robot end moving at the intended velocity.

    Inside the segment the foot point slides along the line and only the obstacle's
    normal velocity counts; at the robot end the end itself moves; the target end is fixed.
    """
    u = segment_parameter(point, path.robot, path.target)
    foot_x = path.robot[0] + u * (path.target[0] - path.robot[0])
    foot_y = path.robot[1] + u * (path.target[1] - path.robot[1])
    nx, ny = point[0] - foot_x, point[1] - foot_y
    norm = math.hypot(nx, ny)
    if norm == 0.0:
        return 0.0
    end_vx, end_vy = path.intended_velocity if u == 0.0 else (0.0, 0.0)
    return (nx * (velocity[0] - end_vx) + ny * (velocity[1] - end_vy)) / norm


def is_approaching_path(history: History, path: RobotPath,
                        approach: Literal["intended", "literal"], velocity: Vec,
                        r_osz: float) -> bool:
    """Step 3: already within r_osz of the path, or the distance to it decreases."""
    last = history[-1]
    if distance_to_path(last.position, path) < r_osz:
        return True
    if approach == "literal":
        prev = history[-2]
        now = distance_to_path(last.position, path)
        before = point_segment_distance(prev.position, prev.robot_position, path.target)
        return now - before < 0.0
    return path_distance_rate(last.position, velocity, path) < 0.0


def is_static(history: History, track_input: Literal["state", "measured"],
              static_speed: float) -> bool:
    """"Static" (docs/paper.md): slower than ``static_speed``.

    ``"state"``: the track's speed; ``"measured"``: displacement over the stored samples
    divided by their time span.
    """
    last = history[-1]
    if track_input == "state":
        return math.hypot(last.vx, last.vy) < static_speed
    first = history[0]
    span = last.t - first.t
    if span <= 0.0:
        return True
    return math.hypot(last.x - first.x, last.y - first.y) / span < static_speed


def most_critical_obstacle(memory: Mapping[int, History], path: RobotPath,
                           params: PaperParams) -> tuple[int, History] | None:
    """Step 4: of the obstacles passing steps 1-3, the one with the smallest current r.

    Ties go to the smaller id so the choice does not depend on the track order.
    """
    best: tuple[float, int, History] | None = None
    for track_id, history in memory.items():
        if len(history) < OBSERVATIONS_NEEDED:
            continue
        last = history[-1]
        if best is not None and (last.r, track_id) >= (best[0], best[1]):
            continue
        velocity = obstacle_velocity(history, params.track_input)
        if not is_approaching(history, path, params.approach, velocity):
            continue
        r_osz = safe_zone_radius(last.radius, params.safe_zone_distance)
        if is_approaching_path(history, path, params.approach, velocity, r_osz):
            best = (last.r, track_id, history)
    return None if best is None else (best[1], best[2])
