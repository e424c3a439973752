"""The UGV body: an autopilot in guided/offboard mode obeying velocity setpoints.

Two models (``ugv.model``), both with the same setpoint handling and failsafe:

- ``kinematic``, the paper's robot (Sec. II: only v in [0, V], simulated in MATLAB): the
  setpoint, clipped to v_max, is the velocity over the next frame; p1 = p0 + v1 dt.
- ``rover``, as an autopilot flies a real rover: per frame of dt the velocity moves
  towards the setpoint (itself limited to v_max) by at most a_max dt (a vector clip), its
  heading turns by at most ``max_yaw_rate`` dt while moving, then the speed is clipped to
  v_max; the position integrates with the trapezoidal rule p1 = p0 + (v0 + v1) dt / 2,
  exact for the constant acceleration within a frame. Clipping the speed is the
  projection onto the disc |v| <= v_max, which never moves v further from its previous
  value; limiting the turn keeps |v1| and shrinks the angle to v0, so |v1 - v0| only
  shrinks: all limits hold together.

Arming gate (``armed``): a disarmed body takes no setpoint and brakes to rest as on
setpoint loss; arming starts it with no setpoint in force (rest, fresh at that frame),
so nothing sent before a disarm comes back. The autopilot shell decides who may arm
(MAVLink COMMAND_LONG ARM_DISARM) and feeds the result in with :func:`arm_ugv`.

A setpoint stays in force until replaced. When none arrived for more than
``ugv.setpoint_timeout`` s of simulation time (the setpoint-loss failsafe, as PX4's
COM_OF_LOSS_T) the body brakes to a stop: the rover at its maximum deceleration, the
kinematic body at once.
Frames: x north, y east (NED); yaw = atan2(vy, vx) while moving.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from protocol.messages import VehicleState, VelocityCommand
from protocol.scenario import MapConfig, UgvConfig

__all__ = [
    "TIME_EPSILON", "UgvBody", "arm_ugv", "clip_norm", "failsafe_active", "initial_ugv",
    "limit_turn", "ugv_step",
]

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
    armed: bool = True
    """Disarmed, setpoints have no effect and the body brakes to rest."""

    @property
    def vehicle_state(self) -> VehicleState:
        """The body as a :class:`VehicleState` (on the ground: z = 0)."""
        return VehicleState(self.x, self.y, 0.0, self.vx, self.vy, 0.0, self.yaw)


def initial_ugv(cfg: UgvConfig, armed: bool = True) -> UgvBody:
    """The UGV at rest at its start, with no setpoint yet (a zero setpoint at tick 0).

    In-process runs start armed; world_sim starts disarmed and waits for an ARM command.
    """
    return UgvBody(x=float(cfg.start[0]), y=float(cfg.start[1]), armed=armed)


def arm_ugv(body: UgvBody, armed: bool, tick: int) -> UgvBody:
    """The body armed or disarmed at frame ``tick``; arming clears the setpoint in force."""
    if armed == body.armed:
        return body
    if armed:
        return replace(body, armed=True, setpoint=(0.0, 0.0), setpoint_tick=tick)
    return replace(body, armed=False)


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


def limit_turn(v0: tuple[float, float], v1: tuple[float, float],
               max_angle: float) -> tuple[float, float]:
    """``v1`` turned back towards ``v0`` so the heading changes by at most ``max_angle`` (rad).

    Only while moving both before and after (a rover at rest may set off in any direction);
    the speed |v1| is kept.
    """
    speed0, speed1 = math.hypot(*v0), math.hypot(*v1)
    if speed0 <= _MOVING or speed1 <= _MOVING:
        return v1
    # signed angle from v0 to v1: atan2(cross, dot)
    turn = math.atan2(v0[0] * v1[1] - v0[1] * v1[0], v0[0] * v1[0] + v0[1] * v1[1])
    if abs(turn) <= max_angle:
        return v1
    heading = math.atan2(v0[1], v0[0]) + math.copysign(max_angle, turn)
    return speed1 * math.cos(heading), speed1 * math.sin(heading)


def _rover_velocity(body: UgvBody, target: tuple[float, float], cfg: UgvConfig,
                    dt: float) -> tuple[float, float]:
    # Δv = clip(v_sp - v, a_max dt); turn limited to ω_max dt; v1 = clip(v + Δv, v_max)
    dvx, dvy = clip_norm(target[0] - body.vx, target[1] - body.vy, cfg.max_acceleration * dt)
    v1 = limit_turn((body.vx, body.vy), (body.vx + dvx, body.vy + dvy), cfg.max_yaw_rate * dt)
    return clip_norm(v1[0], v1[1], cfg.max_speed)


def ugv_step(
    body: UgvBody, command: VelocityCommand | None, tick: int, cfg: UgvConfig, m: MapConfig
) -> UgvBody:
    """Advance the body one frame from ``tick`` to ``tick + 1``.

    ``command`` is the setpoint that arrived at frame ``tick`` (None: none arrived).
    The centre is kept in [0, width] x [0, height] (start and goal may be corners).
    """
    dt = m.dt
    if body.armed:
        setpoint, setpoint_tick = _accept(body, command, tick)
    else:  # the arming gate: a disarmed autopilot takes no setpoint
        setpoint, setpoint_tick = body.setpoint, body.setpoint_tick
    # disarmed, or after the setpoint-loss timeout, the target is rest: brake at max
    # deceleration
    stopped = not body.armed or _setpoint_lost(setpoint_tick, tick, cfg, dt)
    target = (0.0, 0.0) if stopped else setpoint
    # the setpoint is first limited to v_max, so an over-fast one is reached in finite time
    target = clip_norm(target[0], target[1], cfg.max_speed)
    if cfg.model == "kinematic":
        # the paper's robot: v1 = v_sp, p1 = p0 + v1 dt
        vx, vy = target
        x, vx = _clamp(body.x + vx * dt, vx, m.width)
        y, vy = _clamp(body.y + vy * dt, vy, m.height)
    else:
        vx, vy = _rover_velocity(body, target, cfg, dt)
        # trapezoidal rule: p1 = p0 + (v0 + v1) dt / 2
        x, vx = _clamp(body.x + 0.5 * (body.vx + vx) * dt, vx, m.width)
        y, vy = _clamp(body.y + 0.5 * (body.vy + vy) * dt, vy, m.height)
    yaw = math.atan2(vy, vx) if math.hypot(vx, vy) > _MOVING else body.yaw
    return UgvBody(x, y, vx, vy, yaw, setpoint, setpoint_tick, body.armed)
