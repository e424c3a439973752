"""Static terrain: the scenario's ``[terrain]`` tables, their geometry and their checks.

The paper's robot drives in "unstructured environments" whose map is built first (by the
UAVs) and turned into a global path of waypoints (Introduction, Conclusion). Terrain is
static geometry in the map frame (m):

- ``[[terrain.discs]]``: a circle (``centre``, ``radius``), e.g. a tree trunk;
- ``[[terrain.polygons]]``: a simple polygon (``points``, not self-intersecting);
- ``[[terrain.walls]]``: the points within ``thickness / 2`` of a polyline (round caps);
- ``[terrain.random]``: discs and boxes drawn from the scenario's seed until they cover
  ``coverage`` of the map, and (``place_endpoints``) the UGV start and goal drawn in the
  free space that connects them, at least ``min_distance`` apart: a new world per trial.

Each item is a *core* shapely geometry (a point, a polygon, a polyline) and an inflation
radius; the distance from x to the item is ``distance(core, x) - radius``, exact for
discs and walls (no polygonal approximation of a circle). Items are named by their key,
``terrain.discs[0]``, in collision events and errors. :class:`TerrainMap` is the message
the planner receives (``world/terrain``): in "true map" mode world_sim publishes the
scenario's terrain; a map built by the drone would publish the same type.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon, box
from shapely.geometry.base import BaseGeometry

from protocol.errors import ScenarioError

if TYPE_CHECKING:
    from protocol.scenario import Scenario

__all__ = [
    "RANDOM_STREAM",
    "Disc",
    "GlobalPathConfig",
    "PolygonConfig",
    "RandomTerrainConfig",
    "TerrainConfig",
    "TerrainItem",
    "TerrainMap",
    "WallConfig",
    "check_clear",
    "check_terrain",
    "free_space",
    "item_geometry",
    "place_endpoints",
    "resolve_terrain",
    "terrain_items",
    "terrain_map",
]

Point2 = tuple[float, float]

RANDOM_STREAM = 2
"""The random terrain's generator is ``default_rng([seed, RANDOM_STREAM])``: apart from the
obstacles' ``[seed, 0, i]`` streams, so terrain does not move an obstacle's draws."""


@dataclass(frozen=True, slots=True)
class Disc:
    """A circular obstacle (a tree trunk, a pillar)."""

    centre: Point2 = (0.0, 0.0)
    radius: float = 0.5
    """(m)"""


@dataclass(frozen=True, slots=True)
class PolygonConfig:
    """A simple polygon (a building): its vertices in order, not repeated at the end."""

    points: tuple[Point2, ...] = ()


@dataclass(frozen=True, slots=True)
class WallConfig:
    """A wall: the points within ``thickness / 2`` of the polyline ``points``."""

    points: tuple[Point2, ...] = ()
    thickness: float = 0.2
    """(m)"""


@dataclass(frozen=True, slots=True)
class RandomTerrainConfig:
    """Terrain drawn from the scenario's seed, a new layout per trial."""

    coverage: float = 0.0
    """Fraction of the map covered by drawn discs and boxes; 0 draws none."""
    size: Point2 = (0.3, 1.2)
    """Range of a drawn disc's radius and a box's half side (m)."""
    place_endpoints: bool = False
    """Draw ``ugv.start`` and the goal (``waypoints = [goal]``) in connected free space."""
    min_distance: float = 8.0
    """Smallest start-goal distance (m) when ``place_endpoints`` is on."""


@dataclass(frozen=True, slots=True)
class GlobalPathConfig:
    """The global path: waypoints planned on the terrain map (ugv_planner/global_path.py)."""

    enabled: bool = False
    """Plan the waypoints from the UGV start through each scenario waypoint (the last is
    the goal) around the terrain, instead of driving straight between them."""
    margin: float = 0.15
    """Clearance (m) beyond ``ugv.radius`` the path keeps from terrain."""
    resolution: float = 0.1
    """Grid cell (m) of the search before the line-of-sight shortcut."""
    map: Literal["true", "drone"] = "true"
    """Which map the path is planned on: ``true``, the scenario's terrain (the ablation);
    ``drone``, the drone's occupancy map (``uav/map``, needs ``uav.mode = "survey"``),
    replanned on each new map version (ugv_planner/drone_path.py)."""


@dataclass(frozen=True, slots=True)
class TerrainConfig:
    """Static geometry in the world (module docstring)."""

    discs: tuple[Disc, ...] = ()
    polygons: tuple[PolygonConfig, ...] = ()
    walls: tuple[WallConfig, ...] = ()
    random: RandomTerrainConfig = field(default_factory=RandomTerrainConfig)
    clearance: float = 0.1
    """The UGV start and every waypoint keep ``ugv.radius`` + this (m) from terrain."""

    @property
    def empty(self) -> bool:
        """No terrain at all (the scenario loads and runs as before terrain existed)."""
        return not (self.discs or self.polygons or self.walls or self.random.coverage > 0)


@dataclass(frozen=True, slots=True)
class TerrainItem:
    """One static item on the wire: ``kind`` ``disc`` (one point), ``polygon`` (its ring)
    or ``wall`` (its polyline); ``points`` flat x0, y0, x1, y1, ... (m); ``radius`` the
    inflation of the core (m): the disc's radius, half the wall's thickness, 0."""

    id: str
    kind: str
    points: tuple[float, ...]
    radius: float = 0.0


@dataclass(frozen=True, slots=True)
class TerrainMap:
    """The static map a planner receives on ``world/terrain`` (``source``: ``truth``)."""

    tick: int
    t: float
    stamp_ns: int
    items: tuple[TerrainItem, ...]
    width: float
    height: float
    source: str = "truth"
    schema_version: int = 1


def item_geometry(item: TerrainItem) -> tuple[BaseGeometry, float]:
    """The item's core geometry and inflation radius (m)."""
    xy = np.asarray(item.points, dtype=np.float64).reshape(-1, 2)
    if item.kind == "disc":
        return Point(xy[0]), item.radius
    if item.kind == "polygon":
        return Polygon(xy), item.radius
    return LineString(xy), item.radius


def terrain_map(items: tuple[TerrainItem, ...], width: float, height: float,
                tick: int = 0, t: float = 0.0, stamp_ns: int = 0) -> TerrainMap:
    """The message for ``items`` (the truth's, from :func:`terrain_items`)."""
    return TerrainMap(tick, t, stamp_ns, items, width, height)


def terrain_items(config: TerrainConfig, seed: int, width: float,
                  height: float) -> tuple[TerrainItem, ...]:
    """Every static item: the explicit tables, then the seeded random ones."""
    out = [TerrainItem(f"terrain.discs[{i}]", "disc", d.centre, d.radius)
           for i, d in enumerate(config.discs)]
    out += [TerrainItem(f"terrain.polygons[{i}]", "polygon", _flat(p.points))
            for i, p in enumerate(config.polygons)]
    out += [TerrainItem(f"terrain.walls[{i}]", "wall", _flat(w.points), w.thickness / 2.0)
            for i, w in enumerate(config.walls)]
    if config.random.coverage > 0:
        out += _random_items(config.random, seed, width, height, tuple(out))
    return tuple(out)


def _flat(points: tuple[Point2, ...]) -> tuple[float, ...]:
    return tuple(float(c) for p in points for c in p)


@functools.lru_cache(maxsize=64)
def _random_items(cfg: RandomTerrainConfig, seed: int, width: float, height: float,
                  fixed: tuple[TerrainItem, ...]) -> tuple[TerrainItem, ...]:
    """Discs and boxes, uniform in the map, until their union covers ``cfg.coverage``.

    Each draw: a kind (disc or box, even odds), a size uniform in ``cfg.size``, a centre
    uniform in the map; the union's area is measured after each, so overlaps count once.
    """
    rng = np.random.default_rng([seed, RANDOM_STREAM])
    lo, hi = cfg.size
    union: BaseGeometry = shapely.union_all([_inflated(i) for i in fixed]) if fixed else Point()
    frame = box(0.0, 0.0, width, height)
    target = cfg.coverage * width * height
    out: list[TerrainItem] = []
    while frame.intersection(union).area < target and len(out) < 10_000:
        kind, size = rng.random(), float(rng.uniform(lo, hi))
        cx, cy = (float(v) for v in rng.uniform((0.0, 0.0), (width, height)))
        name = f"terrain.random[{len(out)}]"
        if kind < 0.5:
            item = TerrainItem(name, "disc", (cx, cy), size)
        else:
            item = TerrainItem(name, "polygon", (cx - size, cy - size, cx + size, cy - size,
                                                 cx + size, cy + size, cx - size, cy + size))
        out.append(item)
        union = union.union(_inflated(item))
    return tuple(out)


def _inflated(item: TerrainItem, extra: float = 0.0) -> BaseGeometry:
    core, radius = item_geometry(item)
    r = radius + extra
    return core.buffer(r, quad_segs=16) if r > 0 else core


def check_terrain(config: TerrainConfig) -> None:
    """Raise :class:`ScenarioError` naming the first malformed item."""
    for i, d in enumerate(config.discs):
        if not d.radius > 0:
            raise ScenarioError(f"terrain.discs[{i}].radius: {d.radius!r} must be > 0")
    for i, p in enumerate(config.polygons):
        key = f"terrain.polygons[{i}].points"
        if len(p.points) < 3:
            raise ScenarioError(f"{key}: {len(p.points)} points, a polygon needs at least 3")
        ring = Polygon(p.points)
        if not ring.is_valid or ring.area <= 0:
            raise ScenarioError(f"{key}: self-intersecting (or of zero area)")
    for i, w in enumerate(config.walls):
        if len(w.points) < 2:
            raise ScenarioError(f"terrain.walls[{i}].points: {len(w.points)} points, a wall "
                                "needs at least 2")
        if not w.thickness > 0:
            raise ScenarioError(f"terrain.walls[{i}].thickness: {w.thickness!r} must be > 0")
    r = config.random
    if not 0.0 <= r.coverage < 0.9:
        raise ScenarioError(f"terrain.random.coverage: {r.coverage!r} must be in [0, 0.9)")
    if not 0 < r.size[0] <= r.size[1]:
        raise ScenarioError(f"terrain.random.size: {r.size!r} must be [min, max] with "
                            "0 < min <= max")
    if not config.clearance >= 0:
        raise ScenarioError(f"terrain.clearance: {config.clearance!r} must be >= 0")


def check_clear(items: tuple[TerrainItem, ...], key: str, point: Point2, keep: float) -> None:
    """Raise naming ``key`` when ``point`` lies inside an item or within ``keep`` (m) of it."""
    here = Point(point)
    for item in items:
        core, radius = item_geometry(item)
        gap = float(core.distance(here)) - radius
        where = f"({point[0]!r}, {point[1]!r})"
        if gap <= 0:
            raise ScenarioError(f"{key}: {where} lies inside {item.id}")
        if gap < keep:
            raise ScenarioError(f"{key}: {where} is {gap:.3g} m from {item.id}, closer than "
                                f"ugv.radius + terrain.clearance ({keep!r} m)")


def free_space(items: tuple[TerrainItem, ...], width: float, height: float,
               keep: float) -> BaseGeometry:
    """The map where a centre keeps ``keep`` (m) from every item: its parts are the
    connected regions a robot of that clearance can drive between."""
    frame = box(0.0, 0.0, width, height)
    if not items:
        return frame
    return frame.difference(shapely.union_all([_inflated(i, keep) for i in items]))


def place_endpoints(cfg: RandomTerrainConfig, seed: int, items: tuple[TerrainItem, ...],
                    width: float, height: float, keep: float) -> tuple[Point2, Point2]:
    """A start and a goal in one connected part of the free space, ``min_distance`` apart,
    drawn from the seed's terrain stream after the terrain (so the terrain is the same
    with the endpoints placed or given)."""
    rng = np.random.default_rng([seed, RANDOM_STREAM, 1])
    free = free_space(items, width, height, keep)
    parts = list(getattr(free, "geoms", [free]))
    for _ in range(1000):
        start, goal = (tuple(float(v) for v in p)
                       for p in rng.uniform((0.0, 0.0), (width, height), size=(2, 2)))
        if math.dist(start, goal) < cfg.min_distance:
            continue
        for part in parts:
            if part.contains(Point(start)) and part.contains(Point(goal)):
                return (start[0], start[1]), (goal[0], goal[1])
    raise ScenarioError(f"terrain.random.min_distance: {cfg.min_distance!r} m: no start and "
                        "goal that far apart in one connected free region after 1000 draws")


def resolve_terrain(s: Scenario) -> Scenario:
    """The scenario with its terrain checked and, under ``terrain.random.place_endpoints``,
    its start and goal drawn (the same every time from the seed, so a scenario that went
    through ``to_dict`` resolves to itself)."""
    t = s.terrain
    check_terrain(t)
    g = s.global_path
    if not g.margin >= 0:
        raise ScenarioError(f"global_path.margin: {g.margin!r} must be >= 0")
    if not g.resolution > 0:
        raise ScenarioError(f"global_path.resolution: {g.resolution!r} must be > 0")
    if t.empty:
        return s
    items = terrain_items(t, s.seed, s.map.width, s.map.height)
    keep = s.ugv.radius + t.clearance
    if t.random.place_endpoints:
        # connected at the global path's clearance too, with a grid cell to spare
        joined = s.ugv.radius + max(t.clearance, g.margin + g.resolution)
        start, goal = place_endpoints(t.random, s.seed, items, s.map.width, s.map.height,
                                      joined)
        s = dataclasses.replace(s, ugv=dataclasses.replace(s.ugv, start=start),
                                waypoints=(goal,))
    check_clear(items, "ugv.start", s.ugv.start, keep)
    for i, w in enumerate(s.waypoints):
        check_clear(items, f"waypoints[{i}]", w, keep)
    return s
