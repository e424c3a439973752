"""A sampling planner in velocity space over the tracks' predicted motion (not in the paper).

Each frame it scores a fan of constant setpoints (``headings`` directions at three speeds,
standing still, and straight at the waypoint) by rolling the robot out over ``horizon``
with its own model (the kinematic robot takes the setpoint at once; the rover reaches it
within ``ugv.max_acceleration`` and ``ugv.max_yaw_rate``), kept inside the map as the
world keeps it. Every confirmed track moves from its sensor frame on at its own velocity
and at the acceleration fitted on its velocity history (ugv_planner/track_motion.py) for
``accel_horizon`` s, its speed held to the obstacles' limit, mirrored at the map's borders
as the world moves obstacles (Sec. II-B). A track is a growing disc: the two radii plus
``margin`` (``rover_margin`` for the rover), plus ``z`` standard deviations of its position
and velocity covariance (the uncertainty the paper's planner ignores), plus ``0.5 accel
τ²`` for a change of segment the fit cannot foresee; τ counts from the sensor frame, so
late tracks grow.
Score = implied arrival time (when the rollout reaches the goal, else the horizon plus the
remaining distance at cruise speed) + ``risk`` x the discounted depth of every intrusion
into a disc + ``smooth`` x the change from the last setpoint; a setpoint whose first frame
touches a body (swept) is excluded. The plan record names the most intruded track.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from ugv_planner.params import check_bounds
from ugv_planner.track_motion import AccelerationEstimator
from ugv_planner.velocity_space import (
    FloatArray,
    Obstacles,
    WaypointFollower,
    candidate_velocities,
    obstacles_now,
)

__all__ = ["SamplingParams", "SamplingPlanner"]


@dataclass(frozen=True, slots=True)
class SamplingParams:
    """``[planner.params]`` of ``sampling``."""

    horizon: float = 1.5
    """Rollout length (s)."""
    step: float = 0.1
    """Rollout resolution (s)."""
    headings: int = 32
    margin: float = 0.2
    """Clearance beyond contact that every disc keeps (m), kinematic robot."""
    rover_margin: float = 0.35
    """The same for the rover (m): it cannot dodge within a frame, so it keeps more."""
    z: float = 1.0
    """Standard deviations of the track covariance added to a disc."""
    accel: float = 0.3
    """Unmodelled obstacle acceleration (m/s²) that grows each disc by 0.5 accel τ²."""
    risk: float = 20.0
    """Cost of one metre of intrusion, at τ = 0 (s/m)."""
    discount: float = 0.8
    """Intrusion cost weight lost per second of look-ahead (fraction, per s)."""
    smooth: float = 0.05
    """Cost of changing the setpoint (s per m/s)."""
    accel_window: int = 4
    """Sensor frames of velocity history a track's acceleration is fitted on
    (ugv_planner/track_motion.py); 0 = constant-velocity prediction."""
    accel_horizon: float = 1.0
    """Time from the sensor frame (s) over which the fitted acceleration is extrapolated;
    constant velocity after it (a segment lasts 1-3 s, so the acceleration seen now
    rarely holds much longer)."""

    def __post_init__(self) -> None:
        check_bounds(self, positive=("horizon", "step"),
                     non_negative=("margin", "rover_margin", "z", "accel", "risk", "smooth",
                                   "accel_horizon"), at_least={"headings": 4})
        if self.step > self.horizon:
            raise ValueError(f"step: must be <= horizon ({self.horizon}), got {self.step}")
        if not 0 <= self.discount < 1:
            raise ValueError(f"discount: must be in [0, 1), got {self.discount}")
        if self.accel_window == 1 or self.accel_window < 0:
            raise ValueError(f"accel_window: must be 0 (off) or >= 2, got {self.accel_window}")


class SamplingPlanner:
    """Scores constant setpoints by predicted arrival time and predicted intrusion."""

    Params = SamplingParams

    def __init__(self, scenario: Scenario, params: SamplingParams) -> None:
        self._p = params
        self._speed = scenario.planner.speed
        self._robot_radius = scenario.ugv.radius
        u = scenario.ugv
        self._rover = (None if u.model == "kinematic"
                       else (u.max_acceleration, u.max_yaw_rate, u.max_speed))
        self._margin = params.margin if self._rover is None else params.rover_margin
        self._route = WaypointFollower(scenario.waypoints, scenario.ugv.goal_tolerance)
        self._fan = candidate_velocities(self._speed, params.headings, (1.0, 0.6, 0.3))
        self._tau = np.arange(1, int(round(params.horizon / params.step)) + 1) * params.step
        self._weight = np.power(1.0 - params.discount, self._tau)
        self._last = np.zeros(2)
        self._size = np.array([scenario.map.width, scenario.map.height])
        o = scenario.obstacles
        self._obstacle_speed = o.max_speed
        self._accel = (AccelerationEstimator(o.max_acceleration, params.accel_window)
                       if params.accel_window else None)

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """The lowest-cost setpoint of the fan (straight at the waypoint added to it)."""
        goal = self._route.goal(ugv)
        if goal is None:
            self._last = np.zeros(2)
            return _outputs(tick, t, self._last, -1, self._route.index)
        robot, g = np.array([ugv.x, ugv.y]), np.array(goal)
        heading = g - robot
        straight = heading * (self._speed / max(float(np.hypot(*heading)), 1e-9))
        candidates = np.concatenate((straight[None, :], self._fan))
        paths = self._rollout(robot, np.array([ugv.vx, ugv.vy]), candidates)  # (m, k, 2)
        cost = self._arrival(paths, g) + self._p.smooth * np.linalg.norm(
            candidates - self._last, axis=1)
        obstacles = obstacles_now(tracks, t)
        nearest = -1
        if obstacles.count:
            t_sensor = tracks.source_t
            accel = (np.zeros_like(obstacles.v) if self._accel is None else
                     self._accel.update(obstacles.ids, t_sensor, obstacles.v, obstacles.sigma_v))
            intrusion, blocked, threat = self._intrusion(robot, paths, obstacles, accel,
                                                         t - t_sensor)
            cost = cost + intrusion + np.where(blocked, 1e6, 0.0)
        choice = int(np.argmin(cost))
        if obstacles.count:
            nearest = int(obstacles.ids[threat[choice]])
        self._last = candidates[choice]
        return _outputs(tick, t, self._last, nearest, self._route.index)

    def _rollout(self, robot: FloatArray, v0: FloatArray, candidates: FloatArray) -> FloatArray:
        """Robot centres at each τ for each held setpoint ``(m, k, 2)``, kept in the map.

        Kinematic: p = p0 + v τ. Rover, step by step as its autopilot flies it
        (world_sim/ugv.py): Δv clipped to a_max h, the heading turned by at most ω_max h,
        the speed clipped to v_max, p += (v + v1) h / 2, then the border's wall.
        """
        if self._rover is None:
            tau = self._tau[None, :, None]
            out: FloatArray = np.clip(robot + candidates[:, None, :] * tau, 0.0, self._size)
            return out
        a_max, w_max, v_max = self._rover
        width, height = float(self._size[0]), float(self._size[1])
        h = self._p.step
        target = candidates[:, 0] + 1j * candidates[:, 1]
        v = np.full(target.shape, complex(v0[0], v0[1]))
        p = np.full(target.shape, complex(robot[0], robot[1]))
        points = np.empty((target.size, self._tau.size), dtype=np.complex128)
        for k in range(self._tau.size):
            dv = target - v
            dv = dv * np.minimum(1.0, a_max * h / np.maximum(np.abs(dv), 1e-12))
            v1 = v + dv
            moving = (np.abs(v) > 1e-9) & (np.abs(v1) > 1e-9)
            turn = np.angle(v1 * np.conj(v))
            limited = moving & (np.abs(turn) > w_max * h)
            turned = np.abs(v1) * np.exp(1j * (np.angle(v) + np.sign(turn) * w_max * h))
            v1 = np.where(limited, turned, v1)
            v1 = v1 * np.minimum(1.0, v_max / np.maximum(np.abs(v1), 1e-12))
            p = p + 0.5 * (v + v1) * h
            # the border is a wall, as the world has it: the centre clamped, the outward
            # velocity dropped (so a setpoint into the wall crawls along it, as it does)
            x, y = np.clip(p.real, 0.0, width), np.clip(p.imag, 0.0, height)
            vx = np.where(p.real < 0.0, np.maximum(v1.real, 0.0),
                          np.where(p.real > width, np.minimum(v1.real, 0.0), v1.real))
            vy = np.where(p.imag < 0.0, np.maximum(v1.imag, 0.0),
                          np.where(p.imag > height, np.minimum(v1.imag, 0.0), v1.imag))
            p, v = x + 1j * y, vx + 1j * vy
            points[:, k] = p
        rolled: FloatArray = np.stack((points.real, points.imag), axis=-1)
        return rolled

    def _arrival(self, paths: FloatArray, goal: FloatArray) -> FloatArray:
        """Implied arrival time (s): when the rollout reaches the goal, else the horizon
        plus the remaining distance at cruise speed."""
        remaining = np.linalg.norm(paths - goal, axis=2)  # (m, k)
        reached = remaining <= self._route.tolerance
        first = np.where(reached.any(axis=1), self._tau[reached.argmax(axis=1)], np.inf)
        out: FloatArray = np.minimum(first, self._tau[-1] + remaining[:, -1] / self._speed)
        return out

    def _predict(self, obstacles: Obstacles, accel: FloatArray, age: float) -> FloatArray:
        """Free centres ``(k, n, 2)`` at each look-ahead τ: from the sensor frame (``age``
        s ago) at constant acceleration for ``accel_horizon``, then constant velocity, the
        speed held to the obstacles' limit (trapezoidal steps)."""
        seen = np.concatenate(([0.0, age], age + self._tau))  # (k + 2,)
        pushed = np.minimum(seen, self._p.accel_horizon)
        v = obstacles.v[None, :, :] + accel[None, :, :] * pushed[:, None, None]
        speed = np.linalg.norm(v, axis=2, keepdims=True)
        v = v * np.minimum(1.0, self._obstacle_speed / np.maximum(speed, 1e-12))
        step = np.diff(seen)[:, None, None]
        moved = np.cumsum(0.5 * (v[1:] + v[:-1]) * step, axis=0)  # from the sensor frame
        start = obstacles.p - obstacles.v * age  # the sensor-frame centre
        out: FloatArray = start[None] + moved[1:]
        return out

    def _intrusion(self, robot: FloatArray, paths: FloatArray, obstacles: Obstacles,
                   accel: FloatArray, age: float
                   ) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.intp]]:
        """Discounted intrusion cost ``(m,)``, first-frame contact ``(m,)``, and the index of
        the deepest-intruded track per candidate ``(m,)``."""
        p = self._p
        tau = self._tau[:, None]  # (k, 1)
        age = max(age, 0.0)
        # complex centres x + iy, mirrored at the borders as the world moves them (Sec. II-B):
        # |path - centre| is then one abs over (m, k, n)
        free = self._predict(obstacles, accel, age)  # (k, n, 2)
        folded = _mirror(free, obstacles.radius[None, :, None], self._size)
        centres = folded[..., 0] + 1j * folded[..., 1]
        path = paths[..., 0] + 1j * paths[..., 1]  # (m, k)
        gap = np.abs(path[:, :, None] - centres[None, :, :])  # (m, k, n)
        seen = tau + age
        spread = p.z * np.sqrt(obstacles.sigma_p ** 2 + (obstacles.sigma_v * seen) ** 2)
        touch = obstacles.radius + self._robot_radius
        disc = touch + self._margin + spread + 0.5 * p.accel * seen * seen  # (k, n)
        depth = np.maximum(disc[None] - gap, 0.0)
        cost = p.risk * np.einsum("mkn,k->m", depth, self._weight)
        first = self._first_frame_gap(robot, paths[:, 0, :], obstacles)
        blocked: NDArray[np.bool_] = np.asarray((first < touch + 0.02).any(axis=1))
        threat: NDArray[np.intp] = depth.sum(axis=1).argmax(axis=1)
        return cost, blocked, threat

    def _first_frame_gap(self, robot: FloatArray, end: FloatArray,
                         obstacles: Obstacles) -> FloatArray:
        """Closest centre distance during the first rollout step ``(m, n)`` (swept)."""
        d0 = obstacles.p - robot  # (n, 2)
        e = (obstacles.v * self._p.step)[None, :, :] - (end - robot)[:, None, :]
        s = np.clip(-np.einsum("nk,mnk->mn", d0, e) / (np.einsum("mnk,mnk->mn", e, e)
                                                         + 1e-12), 0.0, 1.0)
        out: FloatArray = np.linalg.norm(d0[None] + s[..., None] * e, axis=2)
        return out


def _mirror(free: FloatArray, radius: FloatArray, size: FloatArray) -> FloatArray:
    """Free positions folded into [r, size - r] per axis (the world's mirroring)."""
    span = np.maximum(size - 2.0 * radius, 1e-9)
    u = np.mod(free - radius, 2.0 * span)
    out: FloatArray = radius + np.where(u <= span, u, 2.0 * span - u)
    return out


def _outputs(tick: int, t: float, velocity: FloatArray, obstacle: int,
             waypoint_index: int) -> tuple[VelocityCommand, PlanState]:
    vx, vy = float(velocity[0]), float(velocity[1])
    return (VelocityCommand(tick, t, vx, vy),
            PlanState(tick, t, 0, 0, obstacle, (), waypoint_index, vx, vy))
