"""Shared pieces of the velocity-space planners (vo, orca, sampling): the tracks as arrays,
candidate velocities, and the time to collision of a velocity against moving circles.

All of them see only the tracks (never truth), predicted from their sensor frame to now
with their own velocity (constant velocity), since a late track is where the obstacle
*was*.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from protocol.messages import TrackList, TrackStatus, VehicleState
from ugv_planner.waypoints import advance_waypoint, at_goal

__all__ = ["Obstacles", "WaypointFollower", "candidate_velocities", "obstacles_now",
           "time_to_collision"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Obstacles:
    """Confirmed tracks at the planning instant: ``(n, 2)`` centres and velocities, ``(n,)``
    radii, ``(n,)`` position and velocity standard deviations (largest axis), ``(n,)`` ids."""

    p: FloatArray
    v: FloatArray
    radius: FloatArray
    sigma_p: FloatArray
    sigma_v: FloatArray
    ids: NDArray[np.int64]

    @property
    def count(self) -> int:
        return int(self.ids.size)


def obstacles_now(tracks: TrackList, t: float) -> Obstacles:
    """The confirmed tracks moved at their own velocity from their sensor frame to ``t``."""
    kept = [k for k in tracks.tracks if k.status is TrackStatus.CONFIRMED]
    if not kept:
        empty = np.empty((0, 2))
        return Obstacles(empty, empty, np.empty(0), np.empty(0), np.empty(0),
                         np.empty(0, dtype=np.int64))
    age = max(0.0, t - tracks.source_t)
    state = np.array([(k.x, k.y, k.vx, k.vy, k.radius) for k in kept], dtype=np.float64)
    cov = np.array([k.covariance if len(k.covariance) == 16 else (0.0,) * 16 for k in kept],
                   dtype=np.float64).reshape(-1, 4, 4)
    # x(t) = x + v age; σ from the largest eigenvalue of each 2x2 block (bounded by its trace)
    p = state[:, :2] + state[:, 2:4] * age
    sigma_p = np.sqrt(np.maximum(cov[:, 0, 0] + cov[:, 1, 1], 0.0))
    sigma_v = np.sqrt(np.maximum(cov[:, 2, 2] + cov[:, 3, 3], 0.0))
    ids = np.array([k.id for k in kept], dtype=np.int64)
    return Obstacles(p, state[:, 2:4].copy(), state[:, 4].copy(), sigma_p, sigma_v, ids)


def candidate_velocities(speed: float, headings: int, levels: Sequence[float]) -> FloatArray:
    """``headings`` directions times each speed fraction in ``levels``, plus standing still:
    ``(headings * len(levels) + 1, 2)``."""
    angles = np.arange(headings) * (2.0 * math.pi / headings)
    unit = np.stack((np.cos(angles), np.sin(angles)), axis=-1)
    rings = [unit * (speed * f) for f in levels]
    return np.concatenate([*rings, np.zeros((1, 2))])


def time_to_collision(robot: FloatArray, velocities: FloatArray, obstacles: Obstacles,
                      reach: FloatArray) -> FloatArray:
    """Earliest τ >= 0 (s) at which each velocity brings the robot within ``reach`` (n,) of
    an obstacle moving at constant velocity: ``(m, n)``, inf if never (Fiorini-Shiller VO).

    |d + w τ| = R with d = p_o - p_r, w = v_o - v: τ = (-d·w - sqrt((d·w)² - |w|²(|d|² - R²)))
    / |w|²; already inside (|d| < R) is τ = 0.
    """
    d = obstacles.p - robot  # (n, 2)
    w = obstacles.v[None, :, :] - velocities[:, None, :]  # (m, n, 2)
    dw = np.einsum("mnk,nk->mn", w, d)
    ww = np.einsum("mnk,mnk->mn", w, w)
    c = np.einsum("nk,nk->n", d, d) - reach * reach  # (n,)
    disc = dw * dw - ww * c[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = (-dw - np.sqrt(np.maximum(disc, 0.0))) / ww
    hit = (disc >= 0.0) & (tau >= 0.0) & (ww > 1e-12)
    out = np.where(hit, tau, np.inf)
    out[:, c < 0.0] = 0.0
    result: FloatArray = out
    return result


class WaypointFollower:
    """The current waypoint of the global path, as the paper's planner follows it."""

    def __init__(self, waypoints: Sequence[tuple[float, float]], tolerance: float) -> None:
        self.waypoints = tuple(waypoints)
        self.tolerance = tolerance
        self.index = 0

    def goal(self, ugv: VehicleState) -> tuple[float, float] | None:
        """The waypoint to head for now, or None once the last one is reached."""
        robot = (ugv.x, ugv.y)
        self.index = advance_waypoint(self.index, robot, self.waypoints, self.tolerance)
        if at_goal(self.index, robot, self.waypoints, self.tolerance):
            return None
        return self.waypoints[self.index]

    def preferred(self, ugv: VehicleState, speed: float) -> FloatArray | None:
        """Velocity straight at the waypoint at ``speed`` (None at the goal)."""
        goal = self.goal(ugv)
        if goal is None:
            return None
        e = np.array([goal[0] - ugv.x, goal[1] - ugv.y])
        norm = float(np.hypot(*e))
        out: FloatArray = e * (speed / norm) if norm > 0 else np.zeros(2)
        return out
