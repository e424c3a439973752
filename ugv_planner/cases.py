"""Reaction decision against the most critical obstacle (Sec. II-A 2, Fig. 3, Fig. 4).

Classification (docs/paper.md table): case 1 no most critical obstacle; case 2 it is in
region II; in region I: case 3 on the path and static, case 4 on the path and moving,
case 5 approaching the path and the robot reaches the collision point first, case 6 its
safe zone reaches the collision point first.

Reactions: 1 and 5 keep heading to the waypoint; 2 turns perpendicular to
obstacle->robot (the perpendicular closer to the target direction); 3, 4 and 6 head for
one of the two intermediate targets of Fig. 4: 3 the shorter path, 4 the side the
obstacle came from, 6 the longer path around its current position.

Ambiguities, resolved here:

- Region II is the robot-centred, axis-aligned quadrant holding the waypoint, closed
  (an obstacle on an axis belongs to it). When the waypoint lies on an axis, the
  "quadrant" is the closed half-plane towards it.
- "On the path": distance to the segment < r_osz. "Static": see ``critical.is_static``.
- Case 4's side: φ increasing (the obstacle moves counter-clockwise about the robot)
  means it came from the clockwise side, so the detour passing it on the robot's right
  is taken. With ``approach = "intended"`` the sign of dφ/dt comes from the velocity
  relative to the intended motion, ``cross(p_o - p_r, v_o - v_intended)`` (docs/paper.md:
  judge the side relative to intended motion); ``"literal"`` compares φ at t0 + 2Δt and
  t0 + 3Δt. No change at all (head-on) falls back to the shorter path.
- Cases 5/6: the cubic through the last four (distance-to-path - r_osz, t) samples gives
  when the safe zone touches the current path; the cubics through the last four x and y
  give where; the collision point is that centre's foot on the path, the robot's time is
  its distance along the path / V. The root is searched from now up to path length / V:
  a later touch, or no root, means the robot passes first, i.e. case 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING, Literal

from ugv_planner.critical import (
    RobotPath,
    distance_to_path,
    is_static,
    obstacle_velocity,
    safe_zone_radius,
)
from ugv_planner.geometry import (
    Vec,
    closest_point_on_segment,
    cubic_extrapolate,
    cubic_through,
    first_root,
    intermediate_targets,
    safe_zone_escape,
    segment_parameter,
)

if TYPE_CHECKING:
    from ugv_planner.memory import Observation
    from ugv_planner.paper_params import PaperParams

__all__ = [
    "Case",
    "CollisionEstimate",
    "Reaction",
    "came_from_side",
    "case_2_away_heading",
    "case_2_heading",
    "classify",
    "collision_estimate",
    "head_for",
    "in_region_ii",
    "inside_safe_zone",
    "react",
]

History = tuple["Observation", ...]


class Case(IntEnum):
    """The six scenarios of Sec. II-A 2.1."""

    CASE_1 = 1
    CASE_2 = 2
    CASE_3 = 3
    CASE_4 = 4
    CASE_5 = 5
    CASE_6 = 6


@dataclass(frozen=True, slots=True)
class CollisionEstimate:
    """Where and when the safe zone first touches the path (Fig. 2, cases 5 and 6)."""

    obstacle_time: float
    """Time from now until the safe zone touches the path (s)."""
    collision_point: Vec
    """The touching point on the path (m)."""
    robot_time: float
    """Time for the robot to reach ``collision_point`` along the path at V (s)."""


@dataclass(frozen=True, slots=True)
class Reaction:
    """What to do this frame: a unit heading, and the intermediate target if there is one."""

    heading: Vec
    intermediate_target: Vec | None = None


def _same_side(offset: float, target_offset: float) -> bool:
    if target_offset > 0.0:
        return offset >= 0.0
    if target_offset < 0.0:
        return offset <= 0.0
    return True


def in_region_ii(point: Vec, robot: Vec, target: Vec) -> bool:
    """Region II (Fig. 2): the robot-centred axis-aligned quadrant that holds the target."""
    return (_same_side(point[0] - robot[0], target[0] - robot[0])
            and _same_side(point[1] - robot[1], target[1] - robot[1]))


def collision_estimate(history: History, path: RobotPath, r_osz: float,
                       t: float) -> CollisionEstimate | None:
    """Cubic extrapolation of the last four samples (Sec. II-A 2.2); None if no touch is
    predicted between now (``t``) and path length / V from now."""
    if path.speed <= 0.0:
        return None
    times = [o.t for o in history[-4:]]
    t_ref = times[-1]
    # gap(t) = distance_to_path(t) - r_osz; the safe zone touches the path at gap = 0
    gaps = cubic_through(times, [distance_to_path(o.position, path) - r_osz
                                 for o in history[-4:]], t_ref)
    if gaps is None:
        return None
    now = t - t_ref
    touch = first_root(gaps, max(0.0, now), now + path.length / path.speed)
    if touch is None:
        return None
    x = cubic_extrapolate(times, [o.x for o in history[-4:]], t_ref + touch)
    y = cubic_extrapolate(times, [o.y for o in history[-4:]], t_ref + touch)
    if x is None or y is None:  # pragma: no cover - gaps would have failed first
        return None
    centre = (x, y)
    point = closest_point_on_segment(centre, path.robot, path.target)
    along = segment_parameter(centre, path.robot, path.target) * path.length
    return CollisionEstimate(touch - now, point, along / path.speed)


def classify(history: History, path: RobotPath, params: PaperParams, t: float) -> Case:
    """The case of the most critical obstacle whose observations are ``history`` (Fig. 3)."""
    last = history[-1]
    if in_region_ii(last.position, path.robot, path.target):
        return Case.CASE_2
    r_osz = safe_zone_radius(last.radius, params.safe_zone_distance)
    if distance_to_path(last.position, path) < r_osz:
        static = is_static(history, params.track_input, params.static_speed)
        return Case.CASE_3 if static else Case.CASE_4
    estimate = collision_estimate(history, path, r_osz, t)
    if estimate is None or estimate.robot_time < estimate.obstacle_time:
        return Case.CASE_5
    return Case.CASE_6


def case_2_heading(obstacle: Vec, robot: Vec, target_direction: Vec) -> Vec:
    """Case 2: the unit perpendicular to obstacle->robot closer to the target direction."""
    ax, ay = robot[0] - obstacle[0], robot[1] - obstacle[1]
    norm = math.hypot(ax, ay)
    if norm == 0.0:
        return target_direction
    ccw = (-ay / norm, ax / norm)
    cw = (ay / norm, -ax / norm)
    ccw_dot = ccw[0] * target_direction[0] + ccw[1] * target_direction[1]
    cw_dot = cw[0] * target_direction[0] + cw[1] * target_direction[1]
    return ccw if ccw_dot >= cw_dot else cw


CROSSING_SPEED = 0.2
"""Below this speed (m/s) across the line of sight, ``away`` keeps the target side."""


def case_2_away_heading(obstacle: Vec, robot: Vec, velocity: Vec, fallback: Vec) -> Vec:
    """Case 2, ``case_2_side = "away"``: the perpendicular opposite to the obstacle's
    motion across the line of sight, so the escape does not run along its path.

    Not in the paper: its case 2 looks at positions only (docs/paper.md, case 2).
    """
    ax, ay = robot[0] - obstacle[0], robot[1] - obstacle[1]
    norm = math.hypot(ax, ay)
    if norm == 0.0:
        return fallback
    ccw = (-ay / norm, ax / norm)
    across = ccw[0] * velocity[0] + ccw[1] * velocity[1]
    if abs(across) < CROSSING_SPEED:
        return fallback
    return (-ccw[0], -ccw[1]) if across > 0.0 else ccw


def came_from_side(history: History, path: RobotPath,
                   approach: Literal["intended", "literal"], velocity: Vec) -> int:
    """Case 4: +1 for the left detour, -1 for the right one, 0 when φ does not change."""
    last = history[-1]
    if approach == "literal":
        dphi = math.remainder(last.phi - history[-2].phi, math.tau)
    else:
        vx, vy = path.intended_velocity
        # dφ/dt ∝ cross(p_o - p_r, v_o - v_intended)
        dphi = ((last.x - path.robot[0]) * (velocity[1] - vy)
                - (last.y - path.robot[1]) * (velocity[0] - vx))
    # φ increasing: it came from the clockwise side, which the right detour passes behind it
    if dphi > 0.0:
        return -1
    return 1 if dphi < 0.0 else 0


def _via_length(robot: Vec, point: Vec, target: Vec) -> float:
    return math.dist(robot, point) + math.dist(point, target)


def _intermediate_target(case: Case, history: History, path: RobotPath,
                         params: PaperParams) -> Vec:
    last = history[-1]
    r_osz = safe_zone_radius(last.radius, params.safe_zone_distance)
    left, right = intermediate_targets(path.robot, path.target, last.position, r_osz)
    left_first = _via_length(path.robot, left, path.target) <= _via_length(
        path.robot, right, path.target)
    shorter, longer = (left, right) if left_first else (right, left)
    if case is Case.CASE_3:
        return shorter
    if case is Case.CASE_6:
        return longer
    velocity = obstacle_velocity(history, params.track_input)
    side = came_from_side(history, path, params.approach, velocity)
    if side == 0:
        return shorter
    return left if side > 0 else right


def _heading_to(robot: Vec, point: Vec, fallback: Vec) -> Vec:
    dx, dy = point[0] - robot[0], point[1] - robot[1]
    norm = math.hypot(dx, dy)
    return (dx / norm, dy / norm) if norm > 0.0 else fallback


def inside_safe_zone(history: History, path: RobotPath, params: PaperParams) -> bool:
    """The robot's centre is already inside the obstacle's safe zone (r < r_osz)."""
    last = history[-1]
    return last.r < safe_zone_radius(last.radius, params.safe_zone_distance)


def react(case: Case, history: History | None, path: RobotPath,
          params: PaperParams) -> Reaction:
    """The reaction of Fig. 4 for ``case`` (``history`` may be None for case 1).

    A robot already inside the safe zone (not a state the paper's reactions cover) takes
    :func:`~ugv_planner.geometry.safe_zone_escape` instead, in every case but 1 and 5.
    """
    if case in (Case.CASE_1, Case.CASE_5) or history is None:
        return Reaction(path.direction)
    if inside_safe_zone(history, path, params):
        velocity = obstacle_velocity(history, params.track_input)
        return Reaction(safe_zone_escape(path.robot, history[-1].position, velocity,
                                         path.target, path.speed))
    if case is Case.CASE_2:
        heading = case_2_heading(history[-1].position, path.robot, path.direction)
        if params.case_2_side == "away":
            velocity = obstacle_velocity(history, params.track_input)
            heading = case_2_away_heading(history[-1].position, path.robot, velocity, heading)
        return Reaction(heading)
    point = _intermediate_target(case, history, path, params)
    return Reaction(_heading_to(path.robot, point, path.direction), point)


def head_for(path: RobotPath, point: Vec) -> Reaction:
    """Head for a held intermediate target ``point``."""
    return Reaction(_heading_to(path.robot, point, path.direction), point)
