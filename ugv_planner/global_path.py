"""The global path: waypoints planned on the terrain map (the paper's Introduction: "global
path planning with any well-known algorithm"; "extracted waypoints are provided to the
robot", and the local planner travels between them).

Steps, as a pure function of the :class:`~protocol.terrain.TerrainMap`:

1. ``inflated_terrain``: every item grown by the clearance c = ``ugv.radius`` +
   ``global_path.margin``; a centre outside it keeps the robot's body c - r_robot clear.
2. ``occupancy_grid``: cells of ``global_path.resolution`` whose centre is inside.
3. :mod:`~ugv_planner.gap_search`: Dijkstra (scipy.sparse.csgraph) over the 8-connected
   cells, edge cost the distance between the points they stand for, from the cell nearest
   the start to the one nearest the goal that each see their point in a straight line. A
   cell whose centre is inside the grown items but within half a cell's diagonal of free
   space stands for a point of its free part, so that a gap narrower than a cell stays
   open. The search runs twice, over the free centres alone and with those gap cells;
   the gap-keeping path is taken only if it is ``GAP_GAIN`` shorter (or the only one),
   since its vertices lie at the very edge of the clearance and its legs are short round
   curves, where the centres' path keeps room a local planner can use.
4. ``shortcut``: line-of-sight shortcutting, greedily: from each kept point, the farthest
   next point of the grid path it sees in a straight line over free space.

The robot's centre may pass anywhere inside the map, as the world keeps it: the map's
border is not grown (the world holds the centre in the map, not the body).

No path (the goal's region is cut off) is :class:`NoGlobalPath`, with its own exit
status (protocol.ExitCode.NO_GLOBAL_PATH); nothing waits for a path that cannot come.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

from protocol.errors import NoGlobalPath
from protocol.scenario import Scenario
from protocol.terrain import TerrainItem, TerrainMap, item_geometry
from ugv_planner.gap_search import GapGrid, neighbour_pairs

if TYPE_CHECKING:
    from scipy.sparse import csr_matrix

GAP_GAIN = 0.05
"""How much shorter (a fraction of its length) the gap-keeping path must be than the
path through free cell centres to be taken instead: the centres' path keeps room beside
its vertices, the gap-keeping one runs at the very edge of the clearance."""

__all__ = ["GAP_GAIN", "NoGlobalPath", "crosses_inflated", "global_waypoints", "grid_graph",
           "inflated_terrain", "occupancy_grid", "path_length", "planned_scenario", "shortcut"]

Point = tuple[float, float]
_SLACK = 1e-3
"""Added to the clearance (m) so that the polygons' chords of a circle err on the safe side."""


def _growth(item: TerrainItem, clearance: float) -> tuple[BaseGeometry, float]:
    """An item's core and how far (m) it grows: its own radius, the clearance, the slack."""
    core, radius = item_geometry(item)
    return core, radius + clearance + _SLACK


def _grown(core: BaseGeometry, grow: float) -> BaseGeometry:
    return core.buffer(grow, quad_segs=32)


def inflated_terrain(terrain: TerrainMap, clearance: float) -> BaseGeometry:
    """The union of every item grown by ``clearance`` (m), prepared for repeated tests."""
    union = shapely.union_all([_grown(*_growth(item, clearance)) for item in terrain.items])
    shapely.prepare(union)
    return union


def crosses_inflated(terrain: TerrainMap, clearance: float, line: LineString) -> bool:
    """Whether ``line`` meets ``inflated_terrain(terrain, clearance)``, with no union: an
    item whose core is farther from the line than its growth is skipped (its grown
    polygon lies inside that distance), the others are grown and tested one by one."""
    for item in terrain.items:
        core, grow = _growth(item, clearance)
        if shapely.dwithin(core, line, grow) and _grown(core, grow).intersects(line):
            return True
    return False


def occupancy_grid(blocked: BaseGeometry, width: float, height: float,
                   resolution: float) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Occupied cells ``(ny, nx)`` and their centres ``(ny, nx, 2)`` (m)."""
    nx, ny = max(1, round(width / resolution)), max(1, round(height / resolution))
    xs = (np.arange(nx) + 0.5) * (width / nx)
    ys = (np.arange(ny) + 0.5) * (height / ny)
    gx, gy = np.meshgrid(xs, ys)
    occupied = np.asarray(shapely.contains_xy(blocked, gx, gy), dtype=bool)
    return occupied, np.stack((gx, gy), axis=-1)


def grid_graph(free: NDArray[np.bool_], pitch: tuple[float, float]) -> csr_matrix:
    """The 8-connected graph of the free cells, weighted by the distance between centres."""
    from scipy import sparse  # scipy loads only when a global path is planned

    a, b = neighbour_pairs(free)
    iy_a, ix_a = np.divmod(a, free.shape[1])
    iy_b, ix_b = np.divmod(b, free.shape[1])
    w = np.hypot((ix_b - ix_a) * pitch[0], (iy_b - iy_a) * pitch[1])
    both = (np.concatenate((w, w)), (np.concatenate((a, b)), np.concatenate((b, a))))
    return sparse.csr_matrix(both, shape=(free.size, free.size))


def _pitch(centres: NDArray[np.float64]) -> tuple[float, float]:
    ny, nx = centres.shape[:2]
    px = float(centres[0, 1, 0] - centres[0, 0, 0]) if nx > 1 else 1.0
    py = float(centres[1, 0, 1] - centres[0, 0, 1]) if ny > 1 else 1.0
    return px, py


def _sees(blocked: BaseGeometry, a: Point, b: Point) -> bool:
    return a == b or not blocked.intersects(LineString([a, b]))


def _anchor(blocked: BaseGeometry, point: Point, free: NDArray[np.bool_],
            centres: NDArray[np.float64]) -> int:
    """The free cell nearest ``point`` that sees it in a straight line, or -1."""
    flat = centres.reshape(-1, 2)
    order = np.argsort(np.hypot(*(flat - point).T))
    for k in order[:400]:
        if free.ravel()[k] and _sees(blocked, point, (float(flat[k, 0]), float(flat[k, 1]))):
            return int(k)
    return -1


def shortcut(blocked: BaseGeometry, path: list[Point]) -> list[Point]:
    """Line-of-sight shortcutting: from each kept point, the farthest next one in sight."""
    out, i = [path[0]], 0
    while i < len(path) - 1:
        j = i + 1
        while j + 1 < len(path) and _sees(blocked, path[i], path[j + 1]):
            j += 1
        out.append(path[j])
        i = j
    return out


def global_waypoints(terrain: TerrainMap, start: Point, goal: Point, clearance: float,
                     resolution: float) -> tuple[Point, ...]:
    """Waypoints from ``start`` (excluded) to ``goal`` (the last) keeping ``clearance`` (m)
    between the robot's centre and every item; raises :class:`NoGlobalPath`."""
    blocked = inflated_terrain(terrain, clearance) if terrain.items else None
    if blocked is None or _sees(blocked, start, goal):
        return (goal,)
    occupied, centres = occupancy_grid(blocked, terrain.width, terrain.height, resolution)
    free = ~occupied
    a, b = _anchor(blocked, start, free, centres), _anchor(blocked, goal, free, centres)
    if a < 0 or b < 0:
        raise NoGlobalPath(f"no global path from {start} to {goal}: "
                           f"{'start' if a < 0 else 'goal'} is walled in at clearance "
                           f"{clearance:g} m")
    pitch = _pitch(centres)
    reach = 0.5 * math.hypot(*pitch)
    loose = ~occupancy_grid(inflated_terrain(terrain, clearance - reach), terrain.width,
                            terrain.height, resolution)[0]
    strict = GapGrid(blocked, centres, pitch, free, free).path(a, b)
    gap = GapGrid(blocked, centres, pitch, free, loose).path(a, b)
    paths = [tuple(shortcut(blocked, [start, *cells, goal])[1:]) for cells in (strict, gap)
             if cells is not None]
    if not paths:
        raise NoGlobalPath(f"no global path from {start} to {goal} at clearance "
                           f"{clearance:g} m")
    if len(paths) == 2 and (path_length(start, paths[1])
                            >= (1.0 - GAP_GAIN) * path_length(start, paths[0])):
        return paths[0]
    return paths[-1]


def path_length(start: Point, path: tuple[Point, ...]) -> float:
    """The length (m) of the legs from ``start`` through ``path``."""
    return sum(math.dist(p, q) for p, q in itertools.pairwise((start, *path)))


def planned_scenario(scenario: Scenario, terrain: TerrainMap) -> Scenario:
    """The scenario as the planner follows it: with ``global_path.enabled`` its waypoints
    are the global path from the start through each given waypoint in turn."""
    g = scenario.global_path
    if not g.enabled:
        return scenario
    clearance = scenario.ugv.radius + g.margin
    points: list[Point] = []
    here = scenario.ugv.start
    for w in scenario.waypoints:
        points += global_waypoints(terrain, here, w, clearance, g.resolution)
        here = w
    return dataclasses.replace(scenario, waypoints=tuple(points))
