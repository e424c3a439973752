"""An example planner plug-in for uav-ugv-cosim: an artificial potential field on the tracks.

The robot is pulled towards its current waypoint and pushed away from every confirmed
track within ``influence`` (m) of it, the push growing as 1/d - 1/influence (Khatib 1986).
It is here to show the plug-in contract (docs/extending/planners.md), not to win: install
with ``pip install -e examples/my_planner`` and run ``--set planner.name=potential``
(or, uninstalled, ``--set planner.name=my_planner:PotentialFieldPlanner`` with
``examples/my_planner`` on ``PYTHONPATH``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from protocol.messages import PlanState, TrackList, TrackStatus, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from ugv_planner import Capability

__all__ = ["PotentialFieldPlanner"]


@dataclass(frozen=True, slots=True)
class Params:
    """``[planner.params]`` of this plug-in (checked by the host: unknown keys, types)."""

    influence: float = 1.5
    """Tracks farther than this from the robot's body do not push (m)."""
    gain: float = 1.0
    """Weight of the push against the unit pull towards the waypoint."""

    def __post_init__(self) -> None:
        # "key: why" -> the host reports "planner.params.key: why", exit 2
        if self.influence <= 0:
            raise ValueError(f"influence: must be > 0, got {self.influence}")
        if self.gain < 0:
            raise ValueError(f"gain: must be >= 0, got {self.gain}")


class PotentialFieldPlanner:
    """Follows the Planner protocol: tracks + own state in, setpoint + plan record out."""

    Params = Params
    capabilities: ClassVar[frozenset[Capability]] = frozenset()
    """What it is beyond the protocol: nothing (it sees only the tracks, as it should)."""

    def __init__(self, scenario: Scenario, params: Params) -> None:
        self._params = params
        self._waypoints = scenario.waypoints
        self._tolerance = scenario.ugv.goal_tolerance
        self._speed = scenario.planner.speed
        self._body = scenario.ugv.radius
        self._index = 0  # the planner's own state: which waypoint it heads for

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """Pull to the waypoint plus push from near tracks, at cruise speed."""
        goal = self._current_goal(ugv)
        if goal is None:
            return (VelocityCommand(tick, t, 0.0, 0.0),
                    PlanState(tick=tick, t=t, case=0, waypoint_index=self._index))
        gx, gy = goal[0] - ugv.x, goal[1] - ugv.y
        norm = math.hypot(gx, gy) or 1.0
        fx, fy = gx / norm, gy / norm
        nearest, nearest_d = -1, math.inf
        for k in tracks.tracks:
            if k.status is not TrackStatus.CONFIRMED:
                continue
            dx, dy = ugv.x - k.x, ugv.y - k.y
            centre = math.hypot(dx, dy) or 1e-9
            d = max(centre - k.radius - self._body, 1e-3)
            if d < self._params.influence:
                push = self._params.gain * (1.0 / d - 1.0 / self._params.influence)
                fx, fy = fx + push * dx / centre, fy + push * dy / centre
            if d < nearest_d:
                nearest, nearest_d = k.id, d
        scale = self._speed / (math.hypot(fx, fy) or 1.0)
        vx, vy = fx * scale, fy * scale
        return (VelocityCommand(tick, t, vx, vy),
                PlanState(tick=tick, t=t, case=0, most_critical_obstacle=nearest,
                          waypoint_index=self._index, vx=vx, vy=vy))

    def _current_goal(self, ugv: VehicleState) -> tuple[float, float] | None:
        while self._index < len(self._waypoints):
            wx, wy = self._waypoints[self._index]
            if math.hypot(wx - ugv.x, wy - ugv.y) > self._tolerance:
                return wx, wy
            self._index += 1
        return None
