"""The world's pure core: ground truth, one frame at a time (docs/design.md, "Functional core").

``World.step`` advances one frame of dt: the UGV's autopilot obeys the setpoint, the
drone moves, the obstacles follow their mirrored trajectories (Sec. II-B), and the
episode is judged. Time is ``tick * dt`` (never an accumulated sum), so it is exact.
Events, in the order they are judged within a frame:

- COLLISION: the bodies touched at the closest approach within the frame (Sec. II-A),
  or the UGV's swept body touched static terrain (``terrain_id`` names the item,
  world_sim/terrain.py); the episode ends and no waypoint is judged in that frame.
- WAYPOINT_REACHED: the UGV centre came within ``ugv.goal_tolerance`` of the current
  waypoint during the frame (closest point of its straight move); it then heads for
  the next. Every waypoint, the last included, reports one.
- GOAL_REACHED: the last waypoint was reached; the outcome is success.
- TIMEOUT: t >= ``scenario.timeout`` (within 1e-9 s) with no other outcome.
"""

from __future__ import annotations

import math
from enum import StrEnum

import numpy as np

from protocol.codec import builder
from protocol.messages import (
    EventKind,
    ObstacleTruth,
    VehicleState,
    VelocityCommand,
    WorldEvent,
    WorldTruth,
)
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap, terrain_items, terrain_map
from world_sim.collision import ComplexArray, FloatArray, as_complex, closest_approach, separation
from world_sim.terrain import StaticTerrain
from world_sim.trajectory import ObstacleField
from world_sim.uav import initial_uav, survey_route, uav_step
from world_sim.ugv import TIME_EPSILON, UgvBody, arm_ugv, initial_ugv, ugv_step

__all__ = ["BLOCK_FRAMES", "Outcome", "World", "segment_point_distance"]

BLOCK_FRAMES = 64
"""Obstacle frames evaluated together (they ignore the robot, Sec. II-B): one numpy call
per block instead of per frame keeps ``World.step`` cheap."""
_obstacle = builder(ObstacleTruth)
"""ObstacleTruth's positional constructor through its slots' setters (~2x its ``__init__``):
the same objects, for the hundreds a frame builds."""


class Outcome(StrEnum):
    """How an episode ended."""

    SUCCESS = "success"
    COLLISION = "collision"
    TIMEOUT = "timeout"


def segment_point_distance(
    a: tuple[float, float], b: tuple[float, float], q: tuple[float, float]
) -> float:
    """Shortest distance (m) from point q to the segment a-b."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    ee = ex * ex + ey * ey
    # s* = clip((q - a)·e / |e|², 0, 1)
    s = 0.0 if ee == 0.0 else min(1.0, max(0.0, ((q[0] - a[0]) * ex + (q[1] - a[1]) * ey) / ee))
    return math.hypot(q[0] - a[0] - s * ex, q[1] - a[1] - s * ey)


class World:
    """Ground truth of one episode; tick 0 is t = 0, each ``step`` adds one frame."""

    def __init__(self, scenario: Scenario, armed: bool = True) -> None:
        self._scenario = scenario
        self._field = ObstacleField(scenario)
        m = scenario.map
        items = terrain_items(scenario.terrain, scenario.seed, m.width, m.height)
        self._terrain_map = terrain_map(items, m.width, m.height)
        self._terrain = None if not items else StaticTerrain(items, m.width, m.height)
        self._ugv: UgvBody = initial_ugv(scenario.ugv, armed)
        self._survey = (survey_route(scenario.uav, scenario.map, scenario.ugv.start)
                        if scenario.uav.mode == "survey" else ())
        self._uav: VehicleState = initial_uav(scenario.uav, scenario.ugv.start, self._survey)
        self._tick = 0
        self._waypoint_index = 0
        self._outcome: Outcome | None = None
        self._path_length = 0.0
        self._radii = scenario.ugv.radius, scenario.obstacles.radius
        self._touch = sum(self._radii)
        self._timeout = scenario.timeout
        # an obstacle moves at most V dt per frame (Eq. 3); slack for rounding
        self._obstacle_reach = scenario.obstacles.max_speed * scenario.map.dt + 1e-9
        self._block_start = 0
        self._block_z: ComplexArray = np.empty((0, 0), dtype=np.complex128)
        self._block_rows: FloatArray = np.empty((0, 0, 4))
        self._z, self._rows = self._frame(0)
        gaps = separation(np.abs(self._z - complex(self._ugv.x, self._ugv.y)), *self._radii)
        self._min_separation = float(gaps.min()) if gaps.size else math.inf
        self._truth = self._build_truth(0)

    def _frame(self, tick: int) -> tuple[ComplexArray, list[list[float]]]:
        # obstacle centres (x + iy) and [x, y, vx, vy] rows at ``tick``, from the block
        j = tick - self._block_start
        if not 0 <= j < len(self._block_rows):
            ticks = np.arange(tick, tick + BLOCK_FRAMES)
            p, v, _ = self._field.sample(ticks * self._scenario.map.dt)  # t = tick dt
            self._block_start, j = tick, 0
            self._block_z = as_complex(p)
            self._block_rows = np.concatenate((p, v), axis=-1)
        # a frame's rows as floats when it comes (a block's at once stalled every 64th)
        return self._block_z[j], self._block_rows[j].tolist()

    # ------------------------------------------------------------------ read-only state
    @property
    def scenario(self) -> Scenario:
        """The scenario in force."""
        return self._scenario

    @property
    def terrain_map(self) -> TerrainMap:
        """The true static map ("true map" mode: what ``world/terrain`` serves)."""
        return self._terrain_map

    @property
    def truth(self) -> WorldTruth:
        """Ground truth at the current tick."""
        return self._truth

    @property
    def tick(self) -> int:
        """Current frame index."""
        return self._tick

    @property
    def t(self) -> float:
        """Current simulation time (s): tick * dt."""
        return self._tick * self._scenario.map.dt

    @property
    def armed(self) -> bool:
        """Whether the UGV's autopilot is armed (it takes setpoints)."""
        return self._ugv.armed

    def arm(self, armed: bool) -> None:
        """Arm or disarm the UGV from the current frame on (see ``world_sim.ugv``)."""
        self._ugv = arm_ugv(self._ugv, armed, self._tick)

    @property
    def done(self) -> bool:
        """True once the episode has an outcome."""
        return self._outcome is not None

    @property
    def outcome(self) -> Outcome | None:
        """How the episode ended; None while it runs."""
        return self._outcome

    @property
    def min_separation(self) -> float:
        """Smallest gap (m) between the bodies so far, within frames included; inf if none."""
        return self._min_separation

    @property
    def path_length(self) -> float:
        """Distance (m) the UGV has driven: the sum of its per-frame displacements."""
        return self._path_length

    # ------------------------------------------------------------------ the frame
    def step(
        self, command: VelocityCommand | None, stamp_ns: int = 0
    ) -> tuple[WorldTruth, tuple[WorldEvent, ...]]:
        """Advance one frame of ``scenario.map.dt`` with the setpoint that arrived now.

        ``command`` is None when no new setpoint arrived this frame (the old one stays in
        force until the setpoint-loss failsafe). ``stamp_ns`` stamps the new truth.
        """
        if self.done:
            raise RuntimeError(f"the episode is over ({self._outcome}); build a new World")
        s = self._scenario
        before = self._ugv
        self._ugv = ugv_step(before, command, self._tick, s.ugv, s.map)
        self._tick += 1
        t = self.t
        self._uav = uav_step(self._uav, (self._ugv.x, self._ugv.y), s.uav, s.map.dt, t,
                             self._survey)
        z, rows = self._frame(self._tick)
        a, b = (before.x, before.y), (self._ugv.x, self._ugv.y)
        self._path_length += math.dist(a, b)
        events = self._judge_collision(a, b, z, t, stamp_ns) or self._judge_terrain(a, b, t,
                                                                                   stamp_ns)
        events += self._judge_waypoints(a, b, t, stamp_ns)
        events += self._judge_timeout(b, t, stamp_ns)
        self._z, self._rows = z, rows
        self._truth = self._build_truth(stamp_ns)
        return self._truth, events

    def _judge_collision(
        self, a: tuple[float, float], b: tuple[float, float], z: ComplexArray, t: float,
        stamp_ns: int,
    ) -> tuple[WorldEvent, ...]:
        if not self._field.count:
            return ()
        b_z = complex(*b)
        # screen: no centre came closer than |d1| - reach within the frame, where
        # reach = V dt + |b - a| bounds |e| (the obstacle's path is at most V dt long)
        reach = self._obstacle_reach + math.dist(a, b)
        if float(np.abs(z - b_z).min()) - reach >= self._min_separation + self._touch:
            return ()  # cannot touch, nor lower the smallest separation
        dist = closest_approach(complex(*a), b_z, self._z, z)
        nearest = float(dist.min())
        # gap = d - (r_robot + r_obstacle); the bodies touch when it is < 0 (Sec. II-A)
        self._min_separation = min(self._min_separation, nearest - self._touch)
        if not nearest < self._touch:
            return ()
        i = int(dist.argmin())
        self._outcome = Outcome.COLLISION
        return (WorldEvent(tick=self._tick, t=t, stamp_ns=stamp_ns, kind=EventKind.COLLISION,
                           obstacle_id=i, distance=float(dist[i])),)

    def _judge_terrain(self, a: tuple[float, float], b: tuple[float, float], t: float,
                       stamp_ns: int) -> tuple[WorldEvent, ...]:
        if self._terrain is None:
            return ()
        hit = self._terrain.swept_contact(a, b, self._radii[0])
        if hit is None:
            return ()
        self._outcome = Outcome.COLLISION
        return (WorldEvent(tick=self._tick, t=t, stamp_ns=stamp_ns, kind=EventKind.COLLISION,
                           distance=hit[1], terrain_id=hit[0]),)

    def _judge_waypoints(
        self, a: tuple[float, float], b: tuple[float, float], t: float, stamp_ns: int
    ) -> tuple[WorldEvent, ...]:
        waypoints, tolerance = self._scenario.waypoints, self._scenario.ugv.goal_tolerance
        events: list[WorldEvent] = []
        while self._outcome is None:
            i = self._waypoint_index
            distance = segment_point_distance(a, b, waypoints[i])
            if distance > tolerance:
                break
            events.append(WorldEvent(tick=self._tick, t=t, stamp_ns=stamp_ns,
                                     kind=EventKind.WAYPOINT_REACHED, waypoint_index=i,
                                     distance=distance))
            if i == len(waypoints) - 1:
                self._outcome = Outcome.SUCCESS
                events.append(WorldEvent(tick=self._tick, t=t, stamp_ns=stamp_ns,
                                         kind=EventKind.GOAL_REACHED, waypoint_index=i,
                                         distance=distance))
            else:
                self._waypoint_index = i + 1
        return tuple(events)

    def _judge_timeout(
        self, b: tuple[float, float], t: float, stamp_ns: int
    ) -> tuple[WorldEvent, ...]:
        if self._outcome is not None or t < self._timeout - TIME_EPSILON:
            return ()
        self._outcome = Outcome.TIMEOUT
        return (WorldEvent(tick=self._tick, t=t, stamp_ns=stamp_ns, kind=EventKind.TIMEOUT,
                           distance=math.dist(b, self._scenario.waypoints[-1])),)

    def _build_truth(self, stamp_ns: int) -> WorldTruth:
        r = self._scenario.obstacles.radius
        make = _obstacle  # slots' setters: a frame builds one per obstacle
        obstacles = tuple([make(i, x, y, vx, vy, r)
                           for i, (x, y, vx, vy) in enumerate(self._rows)])
        return WorldTruth(tick=self._tick, t=self.t, stamp_ns=stamp_ns, obstacles=obstacles,
                          ugv=self._ugv.vehicle_state, uav=self._uav,
                          waypoint_index=self._waypoint_index)
