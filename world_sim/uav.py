"""The helper drone's body: hover over a point, follow the UGV, or survey the map.

The UAV flies at z = -altitude (NED, z down). In ``follow`` mode it moves straight
towards the point above the UGV, at most ``uav.max_speed`` dt per frame. In ``survey``
mode it flies a lawnmower route over the map (:func:`survey_route`, from over the UGV's
start by default) at ``max_speed`` and then goes to the hover point: its goal at time t
is the route's point at arc length ``max_speed * t``, so the survey is a function of
time alone (no hidden leg counter).
"""

from __future__ import annotations

import math

from protocol.messages import VehicleState
from protocol.scenario import MapConfig, UavConfig

__all__ = ["initial_uav", "survey_point", "survey_route", "uav_step"]

Point = tuple[float, float]


def survey_route(cfg: UavConfig, area: MapConfig, ugv_start: Point | None = None
                 ) -> tuple[Point, ...]:
    """Lanes along x, ``survey_spacing`` apart and half a spacing in from the borders,
    flown boustrophedon, ending at the hover point. With ``survey_from = "ugv"`` the
    route begins over ``ugv_start`` and the lanes from the map corner nearest it: the
    robot waits at its start for the map, and a walker can push it off its station onto
    ground the drone had not looked at when the lanes reached it last. Otherwise from
    the origin's corner."""
    start = ugv_start if cfg.survey_from == "ugv" else None
    half = cfg.survey_spacing / 2.0
    lanes = max(1, math.ceil(area.height / cfg.survey_spacing))
    xs = (min(half, area.width / 2.0), max(area.width - half, area.width / 2.0))
    ys = [min(half + k * cfg.survey_spacing, area.height - half) for k in range(lanes)]
    route: list[Point] = []
    if start is not None:
        route.append((float(start[0]), float(start[1])))
        if start[1] > area.height / 2.0:
            ys.reverse()
        if start[0] > area.width / 2.0:
            xs = xs[::-1]
    for k, y in enumerate(ys):
        a, b = xs if k % 2 == 0 else xs[::-1]
        route += [(a, y), (b, y)]
    route.append((float(cfg.hover_point[0]), float(cfg.hover_point[1])))
    return tuple(route)


def survey_point(route: tuple[Point, ...], s: float) -> Point:
    """The point at arc length ``s`` (m) along ``route`` (its end beyond it)."""
    for a, b in zip(route, route[1:], strict=False):
        leg = math.dist(a, b)
        if s <= leg:
            f = s / leg if leg > 0.0 else 0.0
            return a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
        s -= leg
    return route[-1]


def initial_uav(cfg: UavConfig, ugv_start: Point, route: tuple[Point, ...] = ()) -> VehicleState:
    """At rest at altitude over the hover point, over the UGV's start in follow mode, or
    at the start of the survey route."""
    if cfg.mode == "survey" and route:
        x, y = route[0]
    else:
        x, y = cfg.hover_point if cfg.mode == "hover" else ugv_start
    return VehicleState(x=float(x), y=float(y), z=-cfg.altitude)


def uav_step(
    uav: VehicleState, ugv_ground: Point, cfg: UavConfig, dt: float,
    t: float = 0.0, route: tuple[Point, ...] = (),
) -> VehicleState:
    """Advance the drone one frame of ``dt`` (s) to time ``t`` (s) given the UGV's ground
    point (m); ``route`` is the survey route in survey mode."""
    if cfg.mode == "survey" and route:
        goal = survey_point(route, cfg.max_speed * t)
    else:
        goal = cfg.hover_point if cfg.mode == "hover" else ugv_ground
    dx, dy = goal[0] - uav.x, goal[1] - uav.y
    dist = math.hypot(dx, dy)
    if dist == 0.0 and uav.vx == 0.0 and uav.vy == 0.0:
        return uav  # at rest on station (values are immutable, so reuse it)
    reach = cfg.max_speed * dt
    # move straight to the goal point, at most v_max dt this frame
    scale = 1.0 if dist <= reach else reach / dist
    sx, sy = dx * scale, dy * scale
    return VehicleState(x=uav.x + sx, y=uav.y + sy, z=-cfg.altitude,
                        vx=sx / dt, vy=sy / dt, vz=0.0, yaw=uav.yaw)
