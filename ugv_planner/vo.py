"""A velocity-obstacle planner (Fiorini and Shiller 1998), sampled, on the tracks.

Each frame it samples velocities (``headings`` directions at a few speeds, and standing
still) and keeps the admissible ones: outside every track's velocity obstacle within
``time_horizon`` (the robot's body plus the track's, plus ``margin``). It commands the
admissible velocity closest to the preferred one (straight at the waypoint at cruise
speed); when none is admissible, the one with the smallest penalty
``weight / τ_c + |v - v_pref|`` (τ_c its time to collision), as in RVO's sampling.
The obstacles are assumed not to react (they do not, Sec. II-B). On a terrain map
(``Capability.TERRAIN``) the terrain's boundary points within reach of the horizon join
the tracks as zero-velocity obstacles (ugv_planner/terrain_view.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap
from ugv_planner.params import check_bounds
from ugv_planner.planner import Capability
from ugv_planner.terrain_view import TerrainPoints
from ugv_planner.velocity_space import (
    FloatArray,
    WaypointFollower,
    candidate_velocities,
    obstacles_now,
    time_to_collision,
)

__all__ = ["VelocityObstaclePlanner", "VoParams"]


@dataclass(frozen=True, slots=True)
class VoParams:
    """``[planner.params]`` of ``vo``."""

    time_horizon: float = 2.0
    """A velocity is admissible when it collides with no track within this (s)."""
    margin: float = 0.1
    """Clearance added to the sum of the radii (m)."""
    headings: int = 32
    """Sampled directions."""
    weight: float = 2.0
    """Penalty weight of 1 / time to collision when nothing is admissible (m/s · s)."""

    def __post_init__(self) -> None:
        check_bounds(self, positive=("time_horizon",), non_negative=("margin", "weight"),
                     at_least={"headings": 4})


class VelocityObstaclePlanner:
    """Sampled velocity obstacles over constant-velocity tracks (case 0 in the plan record)."""

    Params = VoParams
    capabilities: ClassVar[frozenset[Capability]] = frozenset({Capability.TERRAIN})

    def __init__(self, scenario: Scenario, params: VoParams) -> None:
        self._params = params
        self._speed = scenario.planner.speed
        self._robot_radius = scenario.ugv.radius
        self._route = WaypointFollower(scenario.waypoints, scenario.ugv.goal_tolerance)
        self._candidates = candidate_velocities(self._speed, params.headings, (1.0, 0.5))
        self._terrain: TerrainPoints | None = None

    def see_terrain(self, terrain: TerrainMap) -> None:
        """Treat the map's boundary points as zero-velocity obstacles from now on."""
        self._terrain = TerrainPoints(terrain, 0.25) if terrain.items else None

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """The admissible velocity closest to straight-at-the-waypoint."""
        preferred = self._route.preferred(ugv, self._speed)
        if preferred is None:
            return _outputs(tick, t, np.zeros(2), -1, self._route.index)
        if self._terrain is not None:
            ahead = (self._params.time_horizon * self._speed + self._robot_radius
                     + self._params.margin + self._terrain.radius)
            tracks = self._terrain.tracks(tracks, (ugv.x, ugv.y), ahead + self._terrain.radius)
        obstacles = obstacles_now(tracks, t)
        if obstacles.count == 0:
            return _outputs(tick, t, preferred, -1, self._route.index)
        candidates = np.concatenate((preferred[None, :], self._candidates))
        robot = np.array([ugv.x, ugv.y])
        reach = obstacles.radius + self._robot_radius + self._params.margin
        tau = time_to_collision(robot, candidates, obstacles, reach)
        first = tau.min(axis=1)
        gap = np.linalg.norm(candidates - preferred, axis=1)
        admissible = first > self._params.time_horizon
        if admissible.any():
            choice = int(np.argmin(np.where(admissible, gap, np.inf)))
        else:
            choice = int(np.argmin(self._params.weight / np.maximum(first, 1e-6) + gap))
        nearest = int(obstacles.ids[int(np.argmin(tau[choice]))])
        return _outputs(tick, t, candidates[choice], nearest, self._route.index)


def _outputs(tick: int, t: float, velocity: FloatArray, obstacle: int,
             waypoint_index: int) -> tuple[VelocityCommand, PlanState]:
    vx, vy = float(velocity[0]), float(velocity[1])
    return (VelocityCommand(tick, t, vx, vy),
            PlanState(tick=tick, t=t, case=0, most_critical_obstacle=obstacle,
                      waypoint_index=waypoint_index, vx=vx, vy=vy))
