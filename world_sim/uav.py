"""The helper drone's body: hover over a point, or follow the UGV's ground point.

The UAV flies at z = -altitude (NED, z down). In ``follow`` mode it moves straight
towards the point above the UGV, at most ``uav.max_speed`` dt per frame.
"""

from __future__ import annotations

import math

from protocol.messages import VehicleState
from protocol.scenario import UavConfig

__all__ = ["initial_uav", "uav_step"]


def initial_uav(cfg: UavConfig, ugv_start: tuple[float, float]) -> VehicleState:
    """At rest at altitude over the hover point, or over the UGV's start in follow mode."""
    x, y = cfg.hover_point if cfg.mode == "hover" else ugv_start
    return VehicleState(x=float(x), y=float(y), z=-cfg.altitude)


def uav_step(
    uav: VehicleState, ugv_ground: tuple[float, float], cfg: UavConfig, dt: float
) -> VehicleState:
    """Advance the drone one frame of ``dt`` (s) given the UGV's ground point (m)."""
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
