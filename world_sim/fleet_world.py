"""The world's pure core for a fleet: N UGV bodies and M drones among the obstacles.

Each UGV obeys its own setpoints (world_sim/ugv.py, its own ``ugv`` table) and is judged
as :class:`world_sim.World` judges the one robot, per vehicle and in the same order:
collision (obstacles at the closest approach within the frame, then static terrain, then
the other robots), waypoints, timeout (its own ``timeout_per_metre`` x its own path).
Robot–robot contact is judged swept too (world_sim/collision.py, the other robot's
frame-start and frame-end centres as the moving body) and is a collision of both robots,
kept apart from obstacle and terrain hits (:attr:`FleetWorld.collided_with`).

A robot whose episode ended (goal, collision or timeout) stops where it is and stays a
body: the others must still avoid it, as a robot parked at its goal, or a wreck, would be
avoided on a real site; taking it out would make the fleet's problem easier than the
world it models. The fleet's episode ends when every robot's has.

What the drones sense (:meth:`FleetWorld.bodies`) is every obstacle and then every UGV as
an :class:`~protocol.messages.ObstacleTruth` with id ``obstacle count + UGV index``:
nothing marks a robot there, so they are tracked like obstacles.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from protocol.fleet import follows, uav_scenarios, ugv_scenarios
from protocol.messages import EventKind, ObstacleTruth, VehicleState, VelocityCommand, WorldEvent
from protocol.scenario import Scenario
from protocol.terrain import terrain_items
from world_sim.collision import as_complex, closest_approach
from world_sim.terrain import StaticTerrain
from world_sim.trajectory import ObstacleField
from world_sim.uav import initial_uav, survey_route, uav_step
from world_sim.ugv import TIME_EPSILON, UgvBody, initial_ugv, ugv_step
from world_sim.world import Outcome, segment_point_distance

__all__ = ["FleetDigest", "FleetTruth", "FleetWorld"]

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class FleetTruth:
    """Ground truth of the fleet at one tick."""

    tick: int
    t: float
    obstacles: tuple[ObstacleTruth, ...]
    ugvs: tuple[VehicleState, ...]
    uavs: tuple[VehicleState, ...]
    waypoint_index: tuple[int, ...]


class FleetDigest:
    """SHA-256 of a fleet episode: every frame's per-vehicle states and waypoint indices
    (full ``repr`` precision), then the events that frame made, each with its UGV's index.

    The fleet's twin of world_sim's one-vehicle trajectory digest: the in-process runner
    and world_sim's fleet process feed it the same frames, so equal digests mean the same
    trajectories and the same events, bit for bit."""

    def __init__(self) -> None:
        self._hash = hashlib.sha256()

    def frame(self, truth: FleetTruth) -> None:
        self._hash.update(repr((truth.tick, truth.ugvs, truth.uavs,
                                truth.waypoint_index)).encode())

    def events(self, events: Sequence[tuple[int, WorldEvent]]) -> None:
        for i, e in events:
            self._hash.update(repr((i, str(e.kind), e.tick, e.obstacle_id, e.waypoint_index,
                                    e.distance, e.terrain_id)).encode())

    def hexdigest(self) -> str:
        return self._hash.hexdigest()


class FleetWorld:
    """Ground truth of one fleet episode; tick 0 is t = 0, each ``step`` adds one frame."""

    def __init__(self, scenario: Scenario) -> None:
        self._scenario = scenario
        self.vehicles = ugv_scenarios(scenario)
        """Each UGV as a one-vehicle scenario (protocol.fleet)."""
        self.drones = uav_scenarios(scenario)
        self._follow = follows(scenario)
        keep_out = tuple(p for v in self.vehicles for p in (v.ugv.start, *v.waypoints))
        widest = max(v.ugv.radius for v in self.vehicles)
        self._field = ObstacleField(replace(scenario, ugv=replace(scenario.ugv, radius=widest)),
                                    keep_out)
        m = scenario.map
        items = terrain_items(scenario.terrain, scenario.seed, m.width, m.height)
        self._terrain = None if not items else StaticTerrain(items, m.width, m.height)
        self._bodies: list[UgvBody] = [initial_ugv(v.ugv) for v in self.vehicles]
        self._routes = [survey_route(d.uav, m, self.vehicles[f].ugv.start)
                        if d.uav.mode == "survey" else ()
                        for d, f in zip(self.drones, self._follow, strict=True)]
        self._uavs = [initial_uav(d.uav, self.vehicles[f].ugv.start, r)
                      for d, f, r in zip(self.drones, self._follow, self._routes, strict=True)]
        n = len(self.vehicles)
        self._tick = 0
        self._waypoint = [0] * n
        self._outcome: list[Outcome | None] = [None] * n
        self.collided_with: list[str] = [""] * n
        """Per UGV: ``obstacle``, ``terrain`` or ``robot`` after a collision, else empty."""
        self.end_time: list[float] = [math.inf] * n
        """Per UGV: when its episode ended (s); inf while it runs."""
        self.path_length = [0.0] * n
        self.min_separation = [math.inf] * n
        """Per UGV: smallest gap (m) to an obstacle or another robot so far."""
        self._radius = tuple(v.ugv.radius for v in self.vehicles)
        self._timeouts = tuple(v.timeout for v in self.vehicles)
        self._p = self._field.sample(np.array([0.0]))
        self._truth = self._build_truth()

    # ------------------------------------------------------------------ read-only state
    @property
    def scenario(self) -> Scenario:
        return self._scenario

    @property
    def truth(self) -> FleetTruth:
        return self._truth

    @property
    def tick(self) -> int:
        return self._tick

    @property
    def outcomes(self) -> tuple[Outcome | None, ...]:
        """Per UGV: how its episode ended; None while it runs."""
        return tuple(self._outcome)

    @property
    def done(self) -> bool:
        """True once every UGV's episode has an outcome."""
        return all(o is not None for o in self._outcome)

    def bodies(self) -> tuple[ObstacleTruth, ...]:
        """Everything a drone can sense: the obstacles, then the UGVs (ids after them)."""
        n = self._field.count
        robots = tuple(ObstacleTruth(n + k, u.x, u.y, u.vx, u.vy, r) for k, (u, r)
                       in enumerate(zip(self._truth.ugvs, self._radius, strict=True)))
        return self._truth.obstacles + robots

    # ------------------------------------------------------------------ the frame
    def step(self, commands: Sequence[VelocityCommand | None]
             ) -> tuple[FleetTruth, tuple[tuple[int, WorldEvent], ...]]:
        """Advance one frame with each UGV's setpoint that arrived now (None: none did);
        a UGV whose episode ended ignores its setpoint and stays where it stopped."""
        if self.done:
            raise RuntimeError("the fleet's episode is over; build a new FleetWorld")
        s = self._scenario
        before = list(self._bodies)
        for i, v in enumerate(self.vehicles):
            if self._outcome[i] is None:
                self._bodies[i] = ugv_step(before[i], commands[i], self._tick, v.ugv, s.map)
            else:
                self._bodies[i] = replace(before[i], vx=0.0, vy=0.0)
        self._tick += 1
        t = self._tick * s.map.dt
        for j, d in enumerate(self.drones):
            lead = self._bodies[self._follow[j]]
            self._uavs[j] = uav_step(self._uavs[j], (lead.x, lead.y), d.uav, s.map.dt, t,
                                     self._routes[j])
        p0 = self._p[0][0]
        self._p = self._field.sample(np.array([t]))
        a = [(b.x, b.y) for b in before]
        b = [(u.x, u.y) for u in self._bodies]
        events: list[tuple[int, WorldEvent]] = []
        running = [i for i, o in enumerate(self._outcome) if o is None]
        for i in running:
            self.path_length[i] += math.dist(a[i], b[i])
            events += [(i, e) for e in self._judge_obstacles(i, a[i], b[i], p0, t)]
        events += self._judge_robots(running, a, b, t)
        for i in running:
            events += [(i, e) for e in self._judge_waypoints(i, a[i], b[i], t)]
            events += [(i, e) for e in self._judge_timeout(i, b[i], t)]
        self._truth = self._build_truth()
        return self._truth, tuple(events)

    def _event(self, t: float, kind: EventKind, **detail: Any) -> WorldEvent:
        return WorldEvent(self._tick, t, 0, kind, **detail)

    def _end(self, i: int, outcome: Outcome, t: float, what: str = "") -> None:
        self._outcome[i], self.end_time[i] = outcome, t
        self.collided_with[i] = what

    def _judge_obstacles(self, i: int, a: Point, b: Point, p0: np.ndarray, t: float
                         ) -> list[WorldEvent]:
        touch = self._radius[i] + self._field.radius
        if self._field.count:
            dist = closest_approach(complex(*a), complex(*b), as_complex(p0),
                                    as_complex(self._p[0][0]))
            k = int(dist.argmin())
            self.min_separation[i] = min(self.min_separation[i], float(dist[k]) - touch)
            if dist[k] < touch:
                self._end(i, Outcome.COLLISION, t, "obstacle")
                return [self._event(t, EventKind.COLLISION,
                                   obstacle_id=k, distance=float(dist[k]))]
        hit = self._terrain.swept_contact(a, b, self._radius[i]) if self._terrain else None
        if hit is None:
            return []
        self._end(i, Outcome.COLLISION, t, "terrain")
        return [self._event(t, EventKind.COLLISION, distance=hit[1],
                           terrain_id=hit[0])]

    def _judge_robots(self, running: list[int], a: list[Point], b: list[Point], t: float
                      ) -> list[tuple[int, WorldEvent]]:
        """Swept contact of every pair with a running robot: a collision of each running
        one (a robot whose episode had ended keeps its outcome; it stood still)."""
        events: list[tuple[int, WorldEvent]] = []
        n = self._field.count
        for i in running:
            for k in range(len(self._bodies)):
                if k == i or (k in running and k < i):
                    continue  # each pair once
                d = float(closest_approach(complex(*a[i]), complex(*b[i]),
                                           np.array([complex(*a[k])]),
                                           np.array([complex(*b[k])]))[0])
                touch = self._radius[i] + self._radius[k]
                for me, other in ((i, k), (k, i)):
                    self.min_separation[me] = min(self.min_separation[me], d - touch)
                    if d < touch and me in running and self._outcome[me] is None:
                        self._end(me, Outcome.COLLISION, t, "robot")
                        events.append((me, self._event(t, EventKind.COLLISION,
                                                       obstacle_id=n + other, distance=d)))
        return events

    def _judge_waypoints(self, i: int, a: Point, b: Point, t: float) -> list[WorldEvent]:
        waypoints, tolerance = self.vehicles[i].waypoints, self.vehicles[i].ugv.goal_tolerance
        events: list[WorldEvent] = []
        while self._outcome[i] is None:
            w = self._waypoint[i]
            distance = segment_point_distance(a, b, waypoints[w])
            if distance > tolerance:
                break
            events.append(self._event(t, EventKind.WAYPOINT_REACHED,
                                     waypoint_index=w, distance=distance))
            if w == len(waypoints) - 1:
                self._end(i, Outcome.SUCCESS, t)
                events.append(self._event(t, EventKind.GOAL_REACHED,
                                         waypoint_index=w, distance=distance))
            else:
                self._waypoint[i] = w + 1
        return events

    def _judge_timeout(self, i: int, b: Point, t: float) -> list[WorldEvent]:
        if self._outcome[i] is not None or t < self._timeouts[i] - TIME_EPSILON:
            return []
        self._end(i, Outcome.TIMEOUT, t)
        return [self._event(t, EventKind.TIMEOUT,
                           distance=math.dist(b, self.vehicles[i].waypoints[-1]))]

    def _build_truth(self) -> FleetTruth:
        r = self._field.radius
        p, v = self._p[0][0], self._p[1][0]
        obstacles = tuple(ObstacleTruth(k, float(p[k, 0]), float(p[k, 1]), float(v[k, 0]),
                                        float(v[k, 1]), r) for k in range(self._field.count))
        return FleetTruth(self._tick, self._tick * self._scenario.map.dt, obstacles,
                          tuple(b.vehicle_state for b in self._bodies), tuple(self._uavs),
                          tuple(self._waypoint))
