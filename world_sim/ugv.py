"""The UGV body: an autopilot in guided/offboard mode obeying velocity setpoints.

Per frame of dt the velocity moves towards the setpoint (itself limited to v_max) by at
most a_max dt (a vector clip), then the speed is clipped to v_max; the position integrates
with the trapezoidal rule p1 = p0 + (v0 + v1) dt / 2, exact for the constant acceleration
within a frame.
Clipping the speed is the projection onto the disc |v| <= v_max, which never moves v
further from its previous value, so both limits hold together.

A setpoint stays in force until replaced. When none arrived for more than
``ugv.setpoint_timeout`` s of simulation time (the setpoint-loss failsafe, as PX4's
COM_OF_LOSS_T) the body brakes to a stop at the maximum deceleration.
Frames: x north, y east (NED); yaw = atan2(vy, vx) while moving.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocol.messages import VehicleState, VelocityCommand
from protocol.scenario import MapConfig, UgvConfig

__all__ = ["TIME_EPSILON", "UgvBody", "clip_norm", "failsafe_active", "initial_ugv", "ugv_step"]

TIME_EPSILON = 1e-9
"""Slack (s) on time comparisons, absorbing the rounding of tick * dt."""

_MOVING = 1e-9
"""Below this speed (m/s) the heading is held."""


@dataclass(frozen=True, slots=True)
class UgvBody:
    """The UGV's true state and its autopilot's memory (m, m/s, rad)."""

    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    yaw: float = 0.0
    setpoint: tuple[float, float] = (0.0, 0.0)
    """Velocity setpoint in force (m/s)."""
    setpoint_tick: int = 0
    """Frame at which the setpoint in force arrived."""

    @property
    def vehicle_state(self) -> VehicleState:
        """The body as a :class:`VehicleState` (on the ground: z = 0)."""
        return VehicleState(self.x, self.y, 0.0, self.vx, self.vy, 0.0, self.yaw)


def initial_ugv(cfg: UgvConfig) -> UgvBody:
    """The UGV at rest at its start, with no setpoint yet (a zero setpoint at tick 0)."""
    return UgvBody(x=float(cfg.start[0]), y=float(cfg.start[1]))


def clip_norm(x: float, y: float, limit: float) -> tuple[float, float]:
    """Scale (x, y) down to length ``limit`` when longer: the projection onto the disc."""
    norm = math.hypot(x, y)
    if norm <= limit:
        return x, y
    scale = limit / norm
    return x * scale, y * scale


def failsafe_active(body: UgvBody, tick: int, cfg: UgvConfig, dt: float) -> bool:
    """True when the setpoint in force is older than ``setpoint_timeout`` s at ``tick``."""
    return _setpoint_lost(body.setpoint_tick, tick, cfg, dt)


def _setpoint_lost(setpoint_tick: int, tick: int, cfg: UgvConfig, dt: float) -> bool:
    # (tick - setpoint_tick) dt > setpoint_timeout, with slack for the rounding of dt
    return (tick - setpoint_tick) * dt > cfg.setpoint_timeout + TIME_EPSILON


def _accept(
    body: UgvBody, command: VelocityCommand | None, tick: int
) -> tuple[tuple[float, float], int]:
    # a non-finite setpoint is rejected like a malformed one: the old one stays in force
    if command is None or not (math.isfinite(command.vx) and math.isfinite(command.vy)):
        return body.setpoint, body.setpoint_tick
    return (float(command.vx), float(command.vy)), tick


def _clamp(p: float, v: float, upper: float) -> tuple[float, float]:
    # the map border acts as a wall: clamp the centre, drop the outward velocity
    if p < 0.0:
        return 0.0, max(v, 0.0)
    if p > upper:
        return upper, min(v, 0.0)
    return p, v


def ugv_step(
    body: UgvBody, command: VelocityCommand | None, tick: int, cfg: UgvConfig, m: MapConfig
) -> UgvBody:
    """Advance the body one frame from ``tick`` to ``tick + 1``.

    ``command`` is the setpoint that arrived at frame ``tick`` (None: none arrived).
    The centre is kept in [0, width] x [0, height] (start and goal may be corners).
    """
    setpoint, setpoint_tick = _accept(body, command, tick)
    dt = m.dt
    # after the setpoint-loss timeout the target is rest: brake at max deceleration
    target = (0.0, 0.0) if _setpoint_lost(setpoint_tick, tick, cfg, dt) else setpoint
    # the setpoint is first limited to v_max, so an over-fast one is reached in finite time
    target = clip_norm(target[0], target[1], cfg.max_speed)
    # Δv = clip(v_sp - v, a_max dt); v1 = clip(v + Δv, v_max)
    dvx, dvy = clip_norm(target[0] - body.vx, target[1] - body.vy, cfg.max_acceleration * dt)
    vx, vy = clip_norm(body.vx + dvx, body.vy + dvy, cfg.max_speed)
    # trapezoidal rule: p1 = p0 + (v0 + v1) dt / 2
    x, vx = _clamp(body.x + 0.5 * (body.vx + vx) * dt, vx, m.width)
    y, vy = _clamp(body.y + 0.5 * (body.vy + vy) * dt, vy, m.height)
    yaw = math.atan2(vy, vx) if math.hypot(vx, vy) > _MOVING else body.yaw
    return UgvBody(x, y, vx, vy, yaw, setpoint, setpoint_tick)
