"""The global path on the drone's map (``global_path.map = "drone"``), replanned as it grows.

The paper's pipeline: the UAV maps, the global path is planned on its map, and the local
planner travels between the extracted waypoints (Introduction). :class:`DroneMapPlanner`
wraps the scenario's local planner:

1. Until a map covering ``MIN_COVERAGE`` of the grid has arrived it keeps the UGV at its
   start: planning on a first glimpse would send it into terrain the drone has not looked
   at yet. It keeps station with the scenario's local planner aimed at the start (never
   "at the goal", so a planner that weighs standing still against moving, as
   ``sampling`` does, still steps out of a walker's way and comes back); the paper's
   planner, whose cases judge the robot's own path, stands still there. A keeper that
   declares ``Capability.TERRAIN`` is given the cells mapped occupied so far, each new
   version, grown as in step 5: with no terrain it stepped aside into mapped items. One
   with ``see_unseen`` (``sampling``) is also given the cells not seen yet, bar the
   disc round the start that the scenario keeps free (``unseen_terrain``), which it
   enters only to get out of a walker's way: kept off them, it was hit by walkers it
   could have stepped away from.
2. ``drone_terrain``: the cells believed occupied become terrain, their squares. A cell
   is occupied when its centre is in an item, so an item's edge lies between the centre
   of an occupied cell and that of a free neighbour: the squares' boundary is its
   estimate, wrong by at most half a cell either way.
3. The global path (:func:`~ugv_planner.global_path.global_waypoints`) from the UGV's
   position through the scenario's waypoints not reached yet, at the clearance
   ``ugv.radius + global_path.margin`` from the squares grown by half a cell's diagonal
   (the local planner's view, step 5), so that it keeps the margin beyond what the
   local planner keeps, as on the true map (with less, a robot that reached a waypoint
   within the goal tolerance found the next leg shut to it and stopped); if that finds
   none, the widest path: the largest clearance (to ``WIDEST_TOLERANCE``) that finds
   one, down to half a cell beyond ``ugv.radius``, where the body clears an edge that
   lies as far beyond the squares as it can (a narrower path was driven into such an
   edge). The fixed
   narrow clearance this replaces closed gaps the robot fits through. **Unknown cells count
   as occupied** first: the first path comes when most of the grid is known, and the
   rest may lie where the UGV starts (an item beside the start the drone had not looked
   at yet was driven into), so the path keeps to what the drone has seen, except within
   ``KEEP_CLEAR`` cells of the UGV and of each goal, which must stay reachable. If that
   finds no path, the first plan waits for more of the map until ``UNKNOWN_FREE_COVERAGE``
   of it is known; then, and on a replan, unknown cells count as free (after the survey
   they are a few border cells the footprint missed, and as occupied they could wall in
   a goal). The
   local planner is told the map if it declares ``Capability.TERRAIN`` (step 5).
4. On each new map version it searches again only if a cell that changed since the last
   search (occupied or known) lies within the corridor of the remaining path (its grown
   square within the path's clearance of the legs ahead, ``CORRIDOR_SLACK`` added), or
   if the leg from the UGV to its current waypoint runs into the mapped terrain at the
   path's clearance; otherwise the path stands (a change elsewhere cannot block it; a
   shorter way it might open is left for the next search). The UGV leaves the path to
   get out of a walker's way, and the straight leg from where that left it can cut
   through an item no new cell announces: with the map steady, sampling stood at the
   item's corner, its rollouts all through the item or the gap's far side, and nothing
   searched again. After a search it replans when the new map blocks
   a remaining leg of the current path (the leg from the UGV to its current waypoint
   included), or when the new path is shorter than the remaining one by more than
   ``REPLAN_GAIN``. A replan hands the new waypoints to the local planner in force
   through its ``follow(waypoints)`` (the paper's keeps its memory of the obstacles,
   sampling its last setpoint and acceleration window); a planner without ``follow``
   is built afresh on them.
5. The local planner is given each new version of the map (not only the one the path
   was planned on), unknown cells counted as the path in force counts them, its squares
   grown by half a cell's diagonal, so that its own clearance holds wherever the edge is
   (an edge lies at most half a cell beyond the squares; a box's corner poking
   diagonally into a free cell up to half the diagonal), or by half a cell where the
   path's clearance leaves less than ``LEG_SLACK`` beyond that and ``LOCAL_CLEARANCE``,
   or by what it leaves where it leaves less than half a cell. The growth is round, measured as
   the path's clearance is, so that the path's legs stay open to it.

No path on the drone's map for the first plan is :class:`~protocol.errors.NoGlobalPath`
(raised from :meth:`DroneMapPlanner.plan`), as on the true map; a replan that finds none
(the UGV inside the clearance of an item just mapped, say) keeps the path in force.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

from protocol.errors import NoGlobalPath
from protocol.maps import DensityEstimate, OccupancyMap, unpack_cells
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from protocol.terrain import TerrainItem, TerrainMap
from ugv_planner.global_path import crosses_inflated, global_waypoints, path_length
from ugv_planner.planner import Capability
from ugv_planner.registry import capabilities_of, make_planner

__all__ = ["CORRIDOR_SLACK", "KEEP_CLEAR", "LEG_SLACK", "LOCAL_CLEARANCE",
           "MIN_COVERAGE", "REPLAN_GAIN", "UNKNOWN_FREE_COVERAGE", "WIDEST_TOLERANCE",
           "DroneMapPlanner", "cell_centres", "drone_terrain", "unseen_terrain"]

Point = tuple[float, float]
MIN_COVERAGE = 0.9
"""Share of the grid's cells the drone must have seen before the first path is planned."""
REPLAN_GAIN = 0.1
"""Replan on a free path when the new one is shorter than the remaining one by this share."""
UNKNOWN_FREE_COVERAGE = 0.98
"""The first path counts unknown cells as free only once this share of the grid is known
(step 3); before, with no path through seen cells, the UGV keeps waiting."""
KEEP_CLEAR = 3
"""Unknown cells within the clearance plus this many cells of the UGV and of each goal
count as free (step 3)."""
LOCAL_CLEARANCE = 0.02
"""Clearance (m) beyond ``ugv.radius`` that the local planners keep from the terrain they
are given (sampling's rollout test, ugv_planner/sampling.py): their view's growth
leaves them at least this from the path's legs (step 5)."""
CORRIDOR_SLACK = 0.05
"""Added to the corridor's half-width (m) in step 4: a changed cell this close to the
clearance still triggers a search."""
LEG_SLACK = 0.05
"""How far (m) a leg must stay clear of the local planner's view, beyond its clearance,
for the view to grow to half a cell's diagonal (step 5): grown to what a widest path
left, a robot a few cm off a leg after reaching its waypoint found the leg shut."""
WIDEST_TOLERANCE = 0.01
"""How close (m) the widest path's clearance comes to the largest one that finds a path
(step 3): the bisection stops when its bracket is this narrow."""


def drone_terrain(m: OccupancyMap, width: float, height: float,
                  keep_clear: tuple[Point, ...] | None = None, clear_radius: float = 0.0,
                  growth: float = 0.0) -> TerrainMap:
    """The cells believed occupied as polygon items (step 2 of the module docstring),
    their squares grown by ``growth`` (m, round: step 5); with ``keep_clear`` the unknown
    cells too, except those whose centre lies within ``clear_radius`` (m) of one of its
    points (step 3)."""
    occupied = unpack_cells(m.occupied, m.shape)
    r, (x0, y0) = m.resolution, m.origin
    if keep_clear is not None:
        unknown = ~unpack_cells(m.known, m.shape)
        i, j = np.nonzero(unknown)
        centres = np.column_stack((x0 + (i + 0.5) * r, y0 + (j + 0.5) * r))
        for p in keep_clear:
            near = np.hypot(centres[:, 0] - p[0], centres[:, 1] - p[1]) <= clear_radius
            unknown[i[near], j[near]] = False
        occupied = occupied | unknown
    squares = _squares(m, occupied)
    grown = squares.buffer(growth, quad_segs=8) if growth > 0 else squares
    return _as_terrain(m, (grown,), width, height)


def unseen_terrain(m: OccupancyMap, width: float, height: float, station: Point,
                   free_radius: float) -> TerrainMap:
    """The cells not seen yet (step 1), except the disc of ``free_radius`` (m) round
    ``station`` that the scenario keeps free of terrain (``ugv.radius +
    terrain.clearance`` round the start)."""
    disc = shapely.Point(station).buffer(free_radius, quad_segs=16)
    unseen = _squares(m, ~unpack_cells(m.known, m.shape)).difference(disc)
    # halves either side of the station, so that the disc is no hole (items have none)
    x, big = station[0], 2.0 * (width + height)
    halves = (shapely.box(-big, -big, x, big), shapely.box(x, -big, big, big))
    return _as_terrain(m, tuple(unseen.intersection(h) for h in halves), width, height)


def _squares(m: OccupancyMap, cells: NDArray[np.bool_]) -> BaseGeometry:
    """The union of the set cells' squares."""
    return _squares_of(m.resolution, m.origin, cells.shape, np.packbits(cells).tobytes())


@functools.lru_cache(maxsize=8)
def _squares_of(r: float, origin: tuple[float, float], shape: tuple[int, ...],
                packed: bytes) -> BaseGeometry:
    """``_squares`` by the cells' content, asked for several times per map version (the
    keeper's view, the path's map, the local planner's): a pure function of the key,
    and shapely geometries are immutable, so sharing the union changes nothing."""
    x0, y0 = origin
    bits = np.unpackbits(np.frombuffer(packed, dtype=np.uint8), count=shape[0] * shape[1])
    i, j0, j1 = _runs(bits.astype(bool).reshape(shape))
    out: BaseGeometry = shapely.union_all(
        shapely.box(x0 + i * r, y0 + j0 * r, x0 + (i + 1) * r, y0 + j1 * r))
    return out


def _as_terrain(m: OccupancyMap, parts: tuple[BaseGeometry, ...], width: float,
                height: float) -> TerrainMap:
    """The polygons of ``parts`` as terrain items (their outlines: a hole, a free pocket
    walled in by the cells, is filled)."""
    polygons = [p for g in parts for p in shapely.get_parts(g)
                if isinstance(p, shapely.Polygon) and not p.is_empty]
    items = tuple(
        TerrainItem(f"uav/map[{k}]", "polygon",
                    tuple(shapely.get_coordinates(p.exterior)[:-1].ravel().tolist()))
        for k, p in enumerate(polygons))
    return TerrainMap(m.tick, m.t, 0, items, width, height, source="drone")


def _runs(cells: NDArray[np.bool_]) -> tuple[NDArray[np.int64], ...]:
    """The runs of set cells along each row: row, first column, one past the last (the
    union of a run's squares is one strip, far cheaper to union than its squares)."""
    padded = np.zeros((cells.shape[0], cells.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = cells
    step = np.diff(padded, axis=1)
    rows, first = np.nonzero(step == 1)
    _, last = np.nonzero(step == -1)
    return rows.astype(np.int64), first.astype(np.int64), last.astype(np.int64)


def cell_centres(m: OccupancyMap, cells: NDArray[np.bool_]) -> NDArray[np.float64]:
    """The centres ``(k, 2)`` (m) of the set cells of a grid of ``m``'s shape."""
    i, j = np.nonzero(cells)
    r, (x0, y0) = m.resolution, m.origin
    return np.column_stack((x0 + (i + 0.5) * r, y0 + (j + 0.5) * r))


def coverage(m: OccupancyMap) -> float:
    """Share of the grid's cells seen at least once."""
    return float(unpack_cells(m.known, m.shape).mean())


def _corner_reach(resolution: float) -> float:
    """How far (m) an item can reach beyond its cells' squares: half a cell's diagonal,
    a box's corner poking diagonally into a free cell (step 5; half a cell, the most an
    edge can, let the robot touch such a corner beside a path)."""
    return 0.5 * math.sqrt(2.0) * resolution


class DroneMapPlanner:
    """The scenario's local planner over the global path on the drone's map."""

    def __init__(self, scenario: Scenario, privileged: bool = False) -> None:
        self._scenario = scenario
        self._privileged = privileged
        self._clearance = scenario.ugv.radius + scenario.global_path.margin
        self._inner: Any = None
        self._station: Any = None
        """The planner keeping the UGV at its start until the first path (step 1)."""
        self._keeper_version = -1
        self._station_point: Point = scenario.ugv.start
        """The map version the keeper's terrain was built from."""
        self._path: tuple[Point, ...] = ()
        self._index = 0
        self._goals_done = 0
        self._pending: OccupancyMap | None = None
        self._version = 0
        self._density: DensityEstimate | None = None
        self._path_clearance = self._clearance
        """The clearance the path in force was planned with (a blocked leg is judged by it)."""
        self._keep: tuple[tuple[Point, ...] | None, float] = (None, 0.0)
        """How the path in force counted unknown cells (``drone_terrain``'s keep-clear
        points and radius), for the local planner's view of later versions (step 5)."""
        self._planned_cells: tuple[NDArray[np.bool_], NDArray[np.bool_]] | None = None
        """The map's (occupied, known) cells at the last search (step 4)."""
        self.searches = 0
        """How many times the global path was searched for (step 4 skips the others)."""
        self.replans = 0
        """How many times the path was planned (the first time included)."""

    @property
    def path(self) -> tuple[Point, ...]:
        """The waypoints of the global path in force (empty before the first map)."""
        return self._path

    def see_map(self, m: OccupancyMap) -> None:
        """A map from ``uav/map``: kept for the next frame if it is a new version."""
        if m.version > self._version:
            self._pending = m

    @property
    def critical_radius(self) -> float | None:
        """The r_ca of the local planner in force, if it has one."""
        radius = getattr(self._inner, "critical_radius", None)
        return None if radius is None else float(radius)

    def see_density(self, estimate: DensityEstimate) -> None:
        """The drone's density, for a local planner that chooses r_ca from it (kept for
        the planners built on later replans)."""
        self._density = estimate
        if self._inner is not None and hasattr(self._inner, "see_density"):
            self._inner.see_density(estimate)

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        here = (ugv.x, ugv.y)
        self._count_goals(here)
        if self._pending is not None:
            self._consider(self._pending, here)
            self._pending = None
        if self._inner is None:
            held: tuple[VelocityCommand, PlanState] = self._keeper(here).plan(tracks, ugv,
                                                                              tick, t)
            return held
        command, plan = self._inner.plan(tracks, ugv, tick, t)
        self._index = plan.waypoint_index
        return command, plan

    def _keeper(self, here: Point) -> Any:
        """The local planner aimed at ``here`` with a goal tolerance it never meets (built
        on first use, at the UGV's start)."""
        if self._station is None:
            self._station_point = here
            s = self._scenario
            ugv = dataclasses.replace(s.ugv, goal_tolerance=-1.0)
            self._station = make_planner(dataclasses.replace(s, waypoints=(here,), ugv=ugv),
                                         self._privileged)
        return self._station

    def _keeper_sees(self, m: OccupancyMap, here: Point) -> None:
        """Step 1: the waiting keeper is given the mapped cells (and the unseen ones) on
        each new version."""
        keeper = self._keeper(here)
        if m.version != self._keeper_version and Capability.TERRAIN in capabilities_of(
                type(keeper)):
            self._keeper_version = m.version
            s = self._scenario
            w, h = s.map.width, s.map.height
            keeper.see_terrain(drone_terrain(m, w, h, growth=_corner_reach(m.resolution)))
            if hasattr(keeper, "see_unseen"):
                keeper.see_unseen(unseen_terrain(m, w, h, self._station_point,
                                                 s.ugv.radius + s.terrain.clearance))

    def _count_goals(self, here: Point) -> None:
        goals = self._scenario.waypoints
        tol = self._scenario.ugv.goal_tolerance
        while (self._goals_done < len(goals) - 1
               and math.dist(here, goals[self._goals_done]) <= tol):
            self._goals_done += 1

    def _consider(self, m: OccupancyMap, here: Point) -> None:
        """Step 4: replan on ``m`` if it blocks the path or offers a clearly shorter one."""
        if self._inner is None:
            self._keeper_sees(m, here)
            if coverage(m) < MIN_COVERAGE:
                return
        self._version = m.version
        cells = (unpack_cells(m.occupied, m.shape), unpack_cells(m.known, m.shape))
        if self._inner is not None and not (self._changed_near_path(m, cells, here)
                                            or self._leg_blocked(m, here)):
            self._show_terrain(m)
            return
        self._planned_cells = cells
        self.searches += 1
        s = self._scenario
        goals = tuple(s.waypoints[self._goals_done:])
        keep: tuple[tuple[Point, ...] | None, float] = (
            (here, *goals), self._clearance + KEEP_CLEAR * m.resolution)
        seen_only = drone_terrain(m, s.map.width, s.map.height, *keep)
        terrain = seen_only
        try:
            try:
                new, clearance = self._global_path(seen_only, here, m.resolution)
            except NoGlobalPath:
                if self._inner is None and coverage(m) < UNKNOWN_FREE_COVERAGE:
                    return  # wait for the drone to look where the way out lies
                keep = (None, 0.0)
                terrain = drone_terrain(m, s.map.width, s.map.height)
                new, clearance = self._global_path(terrain, here, m.resolution)
        except NoGlobalPath:
            if self._inner is None:
                raise
            self._show_terrain(m)
            return  # e.g. the UGV is inside a newly mapped item's clearance: keep going
        remaining = self._path[self._index:]
        if self._inner is not None and not self._blocked(terrain, here, remaining) and (
                path_length(here, new) > (1.0 - REPLAN_GAIN) * path_length(here, remaining)):
            self._show_terrain(m)
            return
        self._path, self._index, self._path_clearance, self._keep = new, 0, clearance, keep
        if self._inner is not None and hasattr(self._inner, "follow"):
            self._inner.follow(new)
        else:
            self._inner = make_planner(dataclasses.replace(s, waypoints=new), self._privileged)
            if self._density is not None and hasattr(self._inner, "see_density"):
                self._inner.see_density(self._density)
        self._show_terrain(m)
        self.replans += 1

    def _show_terrain(self, m: OccupancyMap) -> None:
        """Step 5 on every new version of the map, whether or not the path changed: the
        local planner is given the latest cells, as the path in force reads them (unknown
        cells as it counted them, the growth its clearance leaves). A view kept from the
        path's search missed an item's cells mapped free at first and occupied later
        beside the path, and the robot drove into them dodging a walker."""
        s = self._scenario
        if Capability.TERRAIN not in capabilities_of(type(self._inner)):
            return
        self._inner.see_terrain(drone_terrain(
            m, s.map.width, s.map.height, *self._keep,
            growth=self._local_growth(m, self._path_clearance)))

    def _local_growth(self, m: OccupancyMap, clearance: float) -> float:
        """Step 5: how far (m) the squares grow for the local planner: half a cell's
        diagonal where a path of ``clearance`` leaves ``LEG_SLACK`` beyond that and its
        ``LOCAL_CLEARANCE``, else no less than half a cell or what the path leaves."""
        spare = clearance - self._scenario.ugv.radius - LOCAL_CLEARANCE
        edge = min(0.5 * m.resolution, spare)
        return max(0.0, edge, min(_corner_reach(m.resolution), spare - LEG_SLACK))

    def _changed_near_path(self, m: OccupancyMap,
                           cells: tuple[NDArray[np.bool_], NDArray[np.bool_]],
                           here: Point) -> bool:
        """Whether a cell that changed (occupied or known) since the last search lies
        within the corridor of the remaining path: its grown square (half a cell each
        side) within the path's clearance of the legs ahead, from ``here`` on."""
        if self._planned_cells is None:
            return True
        changed = ((cells[0] != self._planned_cells[0])
                   | (cells[1] != self._planned_cells[1]))
        remaining = self._path[self._index:]
        if not changed.any() or not remaining:
            return False
        reach = self._path_clearance + m.resolution * math.sqrt(2.0) + CORRIDOR_SLACK
        centres = cell_centres(m, changed)
        legs = LineString([here, *remaining])
        return bool(shapely.dwithin(legs, shapely.points(centres), reach).any())

    def _leg_blocked(self, m: OccupancyMap, here: Point) -> bool:
        """Whether the leg from ``here`` to the current waypoint runs into ``m``'s terrain,
        unknown cells counted as the path in force counts them (step 4): the UGV may have
        left the path, and no changed cell need lie near it."""
        ahead = self._path[self._index:self._index + 1]
        s = self._scenario
        terrain = drone_terrain(m, s.map.width, s.map.height, *self._keep)
        return self._blocked(terrain, here, ahead)

    def _global_path(self, terrain: TerrainMap, here: Point, cell: float
                     ) -> tuple[tuple[Point, ...], float]:
        """Step 3 at the clearance (the margin beyond half a ``cell``'s diagonal, m), else
        the widest path down to half a cell beyond the radius (bisection on the clearance);
        with the clearance used."""
        high = self._clearance + _corner_reach(cell)
        try:
            return self._path_at(terrain, here, high), high
        except NoGlobalPath:
            low = self._scenario.ugv.radius + max(LOCAL_CLEARANCE, 0.5 * cell)
            best = self._path_at(terrain, here, low)  # none at all: raised from here
        while high - low > WIDEST_TOLERANCE:
            mid = 0.5 * (low + high)
            try:
                best, low = self._path_at(terrain, here, mid), mid
            except NoGlobalPath:
                high = mid
        return best, low

    def _path_at(self, terrain: TerrainMap, here: Point, clearance: float
                 ) -> tuple[Point, ...]:
        g = self._scenario.global_path
        points: list[Point] = []
        for w in self._scenario.waypoints[self._goals_done:]:
            points += global_waypoints(terrain, here, w, clearance, g.resolution)
            here = w
        return tuple(points)

    def _blocked(self, terrain: TerrainMap, here: Point, remaining: tuple[Point, ...]) -> bool:
        if not terrain.items or not remaining:
            return False
        return crosses_inflated(terrain, self._path_clearance - 1e-3,
                                LineString([here, *remaining]))
