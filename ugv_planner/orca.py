"""ORCA (van den Berg et al. 2011) through ``pyrvo``, the RVO2 library's Python binding.

Each frame builds an RVO2 simulation of this instant: the robot as agent 0 with its
telemetry position and velocity and the preferred velocity straight at the waypoint, and
every confirmed track as an agent with the track's position and velocity (preferred = its
own velocity, so it keeps going). One ``do_step`` gives the robot's ORCA velocity, which
is the setpoint. RVO2 shares the avoidance between agents (reciprocity); the obstacles do
not react (Sec. II-B), so the robot takes only half of each correction: the peer as people
use it off the shelf. On a terrain map (``Capability.TERRAIN``) the outlines within RVO2's
obstacle range (τ · speed + radius) are its static obstacles, which it avoids alone
(ugv_planner/terrain_view.py). ``pip install -e ".[peers]"`` installs pyrvo.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from protocol.errors import ScenarioError
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap
from ugv_planner.params import check_bounds
from ugv_planner.planner import Capability
from ugv_planner.terrain_view import TerrainPolygons
from ugv_planner.velocity_space import WaypointFollower, obstacles_now

__all__ = ["OrcaParams", "OrcaPlanner"]


@dataclass(frozen=True, slots=True)
class OrcaParams:
    """``[planner.params]`` of ``orca`` (RVO2's agent settings)."""

    time_horizon: float = 2.0
    """ORCA's τ against other agents (s)."""
    margin: float = 0.1
    """Added to the robot's radius in RVO2 (m)."""
    max_neighbors: int = 10
    """Agents RVO2 considers at most."""
    neighbor_distance: float = 3.0
    """Agents farther than this are ignored (m): the paper planner's r_ca by default, so the
    two see the same neighbourhood."""

    def __post_init__(self) -> None:
        check_bounds(self, positive=("time_horizon", "neighbor_distance"),
                     non_negative=("margin",), at_least={"max_neighbors": 1})


def _rvo() -> Any:
    try:
        import pyrvo
    except ImportError:
        raise ScenarioError("planner.name: 'orca' needs pyrvo: pip install -e \".[peers]\""
                            ) from None
    return pyrvo


class OrcaPlanner:
    """ORCA's velocity for the robot among the tracks, one RVO2 step per frame."""

    Params = OrcaParams
    capabilities: ClassVar[frozenset[Capability]] = frozenset({Capability.TERRAIN})

    def __init__(self, scenario: Scenario, params: OrcaParams) -> None:
        self._rvo = _rvo()
        self._params = params
        self._speed = scenario.planner.speed
        self._radius = scenario.ugv.radius + params.margin
        self._dt = scenario.map.dt
        self._neighbors = params.neighbor_distance
        self._route = WaypointFollower(scenario.waypoints, scenario.ugv.goal_tolerance)
        self._terrain: TerrainPolygons | None = None

    def see_terrain(self, terrain: TerrainMap) -> None:
        """Give RVO2 the map's outlines as static obstacles from now on."""
        self._terrain = TerrainPolygons(terrain) if terrain.items else None

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """One RVO2 step from this instant; the robot's new velocity is the setpoint."""
        preferred = self._route.preferred(ugv, self._speed)
        if preferred is None:
            return _outputs(tick, t, (0.0, 0.0), self._route.index)
        obstacles = obstacles_now(tracks, t)
        p = self._params
        sim = self._rvo.RVOSimulator(self._dt, self._neighbors, p.max_neighbors, p.time_horizon,
                                     p.time_horizon, self._radius, self._speed)
        sim.add_agent([ugv.x, ugv.y])
        sim.set_agent_velocity(0, [ugv.vx, ugv.vy])
        sim.set_agent_pref_velocity(0, [float(preferred[0]), float(preferred[1])])
        for i in range(obstacles.count):
            k = sim.add_agent([float(obstacles.p[i, 0]), float(obstacles.p[i, 1])])
            velocity = [float(obstacles.v[i, 0]), float(obstacles.v[i, 1])]
            sim.set_agent_radius(k, float(obstacles.radius[i]))
            sim.set_agent_max_speed(k, float(np.hypot(*obstacles.v[i])) + 1e-6)
            sim.set_agent_velocity(k, velocity)
            sim.set_agent_pref_velocity(k, velocity)
        if self._terrain is not None:
            reach = p.time_horizon * self._speed + self._radius
            for ring in self._terrain.near((ugv.x, ugv.y), reach):
                sim.add_obstacle(ring)
            sim.process_obstacles()
        sim.do_step()
        v = sim.get_agent_velocity(0)
        return _outputs(tick, t, (float(v.x), float(v.y)), self._route.index)


def _outputs(tick: int, t: float, velocity: tuple[float, float],
             waypoint_index: int) -> tuple[VelocityCommand, PlanState]:
    vx, vy = velocity
    return (VelocityCommand(tick, t, vx, vy),
            PlanState(tick=tick, t=t, case=0, waypoint_index=waypoint_index, vx=vx, vy=vy))
