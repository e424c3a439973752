"""The static world in pictures: terrain, the global path's waypoints, the drone's map.

Shared by the episode picture (compose.record.plot), the animation and the gallery, so a
map looks the same everywhere. Terrain is drawn from the items' exact geometry (the
world's, protocol/terrain.py), filled grey; the global path as the waypoints the local
planner receives (ugv_planner/global_path.py), so a picture shows what the planner was
told to follow. :func:`draw_occupancy` takes an occupancy grid as an array plus its
geometry (origin and cell size), so any map message that carries those can be drawn.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.patches import PathPatch
from matplotlib.path import Path as MplPath
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from protocol.scenario import Scenario
from protocol.terrain import TerrainMap, item_geometry, terrain_items, terrain_map
from ugv_planner.global_path import NoGlobalPath, planned_scenario

__all__ = ["draw_global_path", "draw_occupancy", "draw_terrain", "planned_waypoints",
           "scenario_terrain"]

TERRAIN = "0.55"
"""Fill of static terrain (grey)."""


def scenario_terrain(s: Scenario) -> TerrainMap:
    """The true map of ``s`` (the one world_sim serves on ``world/terrain``)."""
    return terrain_map(terrain_items(s.terrain, s.seed, s.map.width, s.map.height),
                       s.map.width, s.map.height)


def planned_waypoints(s: Scenario, terrain: TerrainMap) -> tuple[tuple[float, float], ...]:
    """The waypoints the local planner follows: the global path's when it is on (none
    when the map has no path), else the scenario's own."""
    try:
        return planned_scenario(s, terrain).waypoints
    except NoGlobalPath:
        return ()


def draw_terrain(ax: Axes, terrain: TerrainMap, label: str = "terrain") -> None:
    """Every item filled, the first one named in the legend."""
    for k, item in enumerate(terrain.items):
        core, radius = item_geometry(item)
        shape = core.buffer(radius, quad_segs=16) if radius > 0 else core
        ax.add_patch(PathPatch(_path_of(shape), fc=TERRAIN, ec="0.3", lw=0.5, zorder=1,
                               label=label if k == 0 else None))


def _path_of(shape: BaseGeometry) -> MplPath:
    """A matplotlib path of a (multi)polygon's rings, holes included."""
    verts: list[NDArray[np.float64]] = []
    codes: list[NDArray[np.uint8]] = []
    for part in getattr(shape, "geoms", [shape]):
        for ring in (part.exterior, *part.interiors):
            xy = np.asarray(shapely.get_coordinates(ring), dtype=np.float64)
            c = np.full(len(xy), MplPath.LINETO, dtype=np.uint8)
            c[0], c[-1] = MplPath.MOVETO, MplPath.CLOSEPOLY
            verts.append(xy)
            codes.append(c)
    return MplPath(np.concatenate(verts), np.concatenate(codes))


def draw_global_path(ax: Axes, start: tuple[float, float],
                     waypoints: Sequence[tuple[float, float]]) -> None:
    """The path through the planned waypoints, each one a small diamond."""
    if not waypoints:
        return
    path = np.array([start, *waypoints])
    ax.plot(path[:, 0], path[:, 1], ls="--", lw=0.8, color="tab:blue", label="global path")
    ax.plot(path[1:-1, 0], path[1:-1, 1], "D", ms=3, color="tab:blue", ls="none",
            label="global path waypoints" if len(path) > 2 else None)


def draw_occupancy(ax: Axes, occupied: NDArray[np.floating] | NDArray[np.bool_],
                   origin: tuple[float, float], resolution: float,
                   label: str = "drone's map (occupied)") -> None:
    """An occupancy grid ``(ny, nx)``: row j, column i is the cell whose lower-left corner
    is ``origin + resolution * (i, j)`` (m); values are occupancy probabilities (0-1) or
    booleans, drawn as a translucent red layer, free cells clear."""
    grid = np.asarray(occupied, dtype=np.float64)
    ny, nx = grid.shape
    x0, y0 = origin
    extent = (x0, x0 + nx * resolution, y0, y0 + ny * resolution)
    rgba = np.zeros((ny, nx, 4))
    rgba[..., 0] = 0.85
    rgba[..., 3] = 0.45 * np.clip(grid, 0.0, 1.0)
    ax.imshow(rgba, origin="lower", extent=extent, interpolation="nearest", zorder=2)
    ax.plot([], [], "s", color=(0.85, 0.0, 0.0, 0.45), label=label)
