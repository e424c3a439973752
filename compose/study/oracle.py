"""The oracle: an upper bound that knows the obstacles' future motion (privileged).

Obstacle motion depends only on the seed, never on the robot (Sec. II-B), so the oracle
rebuilds the episode's :class:`~world_sim.trajectory.ObstacleField` from the scenario and
searches, before the first frame, a collision-free path in space-time for the robot model
in force: A* over frames, each node a robot state at a frame, each edge one frame of a
constant setpoint from a fan (``headings`` directions at full and half speed, and
standing still) moved by world_sim's own ``ugv_step`` and checked with the world's swept
collision test plus ``clearance``; cost = frames, heuristic = remaining path length at
full speed (around terrain, the grid distance round it), weighted (``weight``) to find a
path fast rather than the fastest one.
States in the same ``cell`` (and, for the rover, the same velocity bin) at the same frame
are merged. It then replays the setpoints. When the search exhausts its
``max_expansions`` without reaching the goal, the episode counts as unsolvable for that
robot model (``solvable = False``); the oracle then stands still (driving straight at
the goal ran into terrain), and the episode ends at its timeout or a walker.

On a terrain map (``Capability.TERRAIN``, the true map world_sim serves) an edge is also
dropped when its straight move comes within ``ugv.radius + clearance`` of an item (the
world's own swept test, on the grown union), so "solvable" never counts a path through
terrain. With ``global_path.enabled`` it still searches to the scenario's own waypoints
(those the world judges, which the obstacles' starts keep out of), not the global
path's: the registry builds a privileged plug-in on the world's scenario.

It sees truth, so only the in-process runner and sweeps build it (it declares
``Capability.PRIVILEGED``); the ``ugv-planner`` process refuses it.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from protocol.mavlink import as_received_command
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap
from ugv_planner.global_path import grid_graph, inflated_terrain, occupancy_grid
from ugv_planner.planner import Capability
from world_sim.trajectory import ObstacleField
from world_sim.ugv import UgvBody, initial_ugv, ugv_step
from world_sim.world import segment_point_distance

__all__ = ["HEURISTIC_CELL", "OracleParams", "OraclePlanner", "search_path"]

HEURISTIC_CELL = 0.2
"""Cell (m) of the grid the heuristic's distances are measured on around terrain."""


@dataclass(frozen=True, slots=True)
class OracleParams:
    """``[planner.params]`` of ``oracle``."""

    clearance: float = 0.02
    """Gap kept beyond contact (m): covers the float32 rounding of the MAVLink setpoints."""
    headings: int = 16
    cell: float = 0.1
    """Positions closer than this at the same frame are one search state (m)."""
    max_expansions: int = 300_000
    """Search budget (nodes). Most episodes need a few hundred; at 30,000 the search gave
    up on 0.1-0.2 % of paper episodes that 200,000 solved."""
    weight: float = 2.0
    """Weighted A* (f = frames + weight h): finds a path with far fewer expansions, at the
    price of a path up to ``weight`` times slower than the fastest."""

    def __post_init__(self) -> None:
        if self.clearance < 0:
            raise ValueError(f"clearance: must be >= 0, got {self.clearance}")
        if self.headings < 4:
            raise ValueError(f"headings: must be >= 4, got {self.headings}")
        if self.cell <= 0:
            raise ValueError(f"cell: must be > 0, got {self.cell}")
        if self.weight < 1:
            raise ValueError(f"weight: must be >= 1, got {self.weight}")
        if self.max_expansions < 1:
            raise ValueError(f"max_expansions: must be >= 1, got {self.max_expansions}")


@dataclass(frozen=True, slots=True)
class _Node:
    tick: int
    body: UgvBody
    waypoint: int
    parent: _Node | None
    setpoint: tuple[float, float]


def _fan(speed: float, headings: int) -> list[tuple[float, float]]:
    out = [(0.0, 0.0)]
    for f in (1.0, 0.5):
        for i in range(headings):
            a = 2.0 * math.pi * i / headings
            out.append((speed * f * math.cos(a), speed * f * math.sin(a)))
    # the setpoints as the world receives them (float32 on the MAVLink wire)
    rounded = (as_received_command(VelocityCommand(0, 0.0, vx, vy)) for vx, vy in out)
    return [(c.vx, c.vy) for c in rounded]


def _remaining(scenario: Scenario, x: float, y: float, waypoint: int) -> float:
    points = [(x, y), *scenario.waypoints[waypoint:]]
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


class _Geodesic:
    """The heuristic on a terrain map: the grid distance (``HEURISTIC_CELL`` cells,
    8-connected, around ``blocked``) to each waypoint, then straight on; the straight
    distance alone sends a weighted search into every dead end on the way (at 30 %
    coverage it ran out of budget on layouts that have a path)."""

    def __init__(self, scenario: Scenario, blocked: BaseGeometry) -> None:
        from scipy.sparse.csgraph import dijkstra

        m = scenario.map
        occupied, centres = occupancy_grid(blocked, m.width, m.height, HEURISTIC_CELL)
        self._shape = occupied.shape
        self._pitch = (m.width / occupied.shape[1], m.height / occupied.shape[0])
        graph = grid_graph(~occupied, self._pitch)
        flat = centres.reshape(-1, 2)
        goals = [int(np.argmin(np.hypot(*(flat - w).T) + 1e9 * occupied.ravel()))
                 for w in scenario.waypoints]
        self._field = dijkstra(graph, indices=goals)  # (waypoints, cells)
        self._after = [_remaining(scenario, *w, k + 1) for k, w in enumerate(scenario.waypoints)]
        self._scenario = scenario

    def __call__(self, x: float, y: float, waypoint: int) -> float:
        ny, nx = self._shape
        i = min(max(int(y / self._pitch[1]), 0), ny - 1)
        j = min(max(int(x / self._pitch[0]), 0), nx - 1)
        d = float(self._field[waypoint, i * nx + j])
        if not math.isfinite(d):
            return _remaining(self._scenario, x, y, waypoint)
        return d + self._after[waypoint]


def search_path(scenario: Scenario, params: OracleParams, blocked: BaseGeometry | None = None
                ) -> list[tuple[float, float]] | None:
    """The setpoint of every frame of a collision-free path to the goal, or None; with
    ``blocked`` (the terrain grown by the body and the clearance), around it."""
    dt, speed = scenario.map.dt, scenario.ugv.max_speed
    frames = int(math.floor(scenario.timeout / dt + 1e-9))
    z = _Future(ObstacleField(scenario), dt, frames)
    touch = scenario.ugv.radius + scenario.obstacles.radius + params.clearance
    fan = _fan(min(speed, scenario.planner.speed), params.headings)
    per_frame = speed * dt
    start = _Node(0, initial_ugv(scenario.ugv), 0, None, (0.0, 0.0))
    remaining = (functools.partial(_remaining, scenario) if blocked is None
                 else _Geodesic(scenario, blocked))
    seen: set[tuple[int, ...]] = set()
    order = itertools.count()
    queue = [(0.0, 0, next(order), start)]
    for _ in range(params.max_expansions):
        if not queue:
            return None
        node = heapq.heappop(queue)[3]
        key = _key(node, params.cell, scenario.ugv.model == "rover")
        if key in seen or node.tick >= frames:
            continue
        seen.add(key)
        for child in _children(node, fan, z, touch, scenario, blocked):
            if child.waypoint == len(scenario.waypoints):
                return _setpoints(child)
            h = remaining(child.body.x, child.body.y, child.waypoint) / per_frame
            heapq.heappush(queue, (child.tick + params.weight * h, child.tick, next(order),
                                   child))
    return None


class _Future:
    """The obstacles' centres at frames 0..frames as complex numbers, sampled in blocks of
    ``BLOCK`` frames as the search first reaches them: a search that finds the goal early
    never draws (nor bounces at terrain) the walkers' motion up to the timeout. Each
    frame's centres are those one ``sample`` of every frame gives (a frame's value does
    not depend on the other times sampled with it)."""

    BLOCK = 64

    def __init__(self, field: ObstacleField, dt: float, frames: int) -> None:
        self._field, self._dt, self._frames = field, dt, frames
        self.count = field.count
        self._z = np.zeros((0, field.count), dtype=np.complex128)

    def rows(self, k: int) -> np.ndarray:
        """Frames ``k`` and ``k + 1``, ``(2, n)``."""
        while self._z.shape[0] < min(k + 2, self._frames + 1):
            start = self._z.shape[0]
            stop = min(start + self.BLOCK, self._frames + 1)
            p, _, _ = self._field.sample(np.arange(start, stop) * self._dt)
            self._z = np.concatenate((self._z, p[..., 0] + 1j * p[..., 1]))
        return self._z[k:k + 2]


def _key(node: _Node, cell: float, rover: bool) -> tuple[int, ...]:
    b = node.body
    key = (node.tick, node.waypoint, round(b.x / cell), round(b.y / cell))
    return (*key, round(b.vx / 0.25), round(b.vy / 0.25)) if rover else key


def _children(node: _Node, fan: list[tuple[float, float]], z: _Future, touch: float,
              scenario: Scenario, blocked: BaseGeometry | None) -> list[_Node]:
    """The nodes one frame later, one per setpoint, that touch no obstacle nor terrain
    (swept)."""
    k = node.tick
    t = k * scenario.map.dt
    bodies = [ugv_step(node.body, VelocityCommand(k, t, vx, vy), k, scenario.ugv, scenario.map)
              for vx, vy in fan]
    a = complex(node.body.x, node.body.y)
    ok = np.ones(len(fan), dtype=bool)
    if z.count:
        b = np.array([complex(body.x, body.y) for body in bodies])
        now, then = z.rows(k)
        d0 = now[None, :] - a
        e = (then[None, :] - b[:, None]) - d0
        s = np.clip(-(d0 * e.conjugate()).real / ((e * e.conjugate()).real + 1e-300), 0.0, 1.0)
        ok = (np.abs(d0 + s * e) >= touch).all(axis=1)
    if blocked is not None:
        ok &= ~_into_terrain(blocked, (node.body.x, node.body.y), bodies)
    out = []
    for i in np.flatnonzero(ok):
        body = bodies[i]
        waypoint = node.waypoint
        tolerance = 0.9 * scenario.ugv.goal_tolerance  # a margin on the world's own test
        while (waypoint < len(scenario.waypoints) and segment_point_distance(
                (node.body.x, node.body.y), (body.x, body.y),
                scenario.waypoints[waypoint]) <= tolerance):
            waypoint += 1
        out.append(_Node(k + 1, body, waypoint, node, fan[i]))
    return out


def _into_terrain(blocked: BaseGeometry, a: tuple[float, float],
                  bodies: list[UgvBody]) -> np.ndarray:
    """Which straight moves from ``a`` to each body's position enter ``blocked``."""
    ends = np.array([(body.x, body.y) for body in bodies])
    starts = np.broadcast_to(np.asarray(a, dtype=np.float64), ends.shape)
    moves = shapely.linestrings(np.stack((starts, ends + 1e-9), axis=1))
    hit: np.ndarray = np.asarray(shapely.intersects(blocked, moves), dtype=bool)
    return hit


def _setpoints(node: _Node) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    current: _Node | None = node
    while current is not None and current.parent is not None:
        out.append(current.setpoint)
        current = current.parent
    return out[::-1]


class OraclePlanner:
    """Replays the space-time path found before the first frame; ``solvable`` says if
    there was one (None before the first frame)."""

    Params = OracleParams
    capabilities: ClassVar[frozenset[Capability]] = frozenset(
        {Capability.PRIVILEGED, Capability.SOLVABLE, Capability.TERRAIN})
    solvable: bool | None = None
    """Whether the search found a path (the sweep's ``solvable`` column)."""

    def __init__(self, scenario: Scenario, params: OracleParams) -> None:
        self._scenario = scenario
        self._params = params
        self._setpoints: list[tuple[float, float]] | None = None
        self._blocked: BaseGeometry | None = None

    def see_terrain(self, terrain: TerrainMap) -> None:
        """Search around the map's items (grown by the body and the clearance)."""
        self._blocked = (inflated_terrain(terrain, self._scenario.ugv.radius
                                          + self._params.clearance) if terrain.items else None)

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """The path's setpoint for ``tick``; standing still when there is no path (an
        unsolved episode drives into nothing: it is counted by ``solvable``)."""
        if self.solvable is None:
            self._setpoints = search_path(self._scenario, self._params, self._blocked)
            self.solvable = self._setpoints is not None
        vx, vy = 0.0, 0.0
        if self._setpoints is not None and tick < len(self._setpoints):
            vx, vy = self._setpoints[tick]
        return (VelocityCommand(tick, t, vx, vy),
                PlanState(tick=tick, t=t, case=0, vx=vx, vy=vy))
