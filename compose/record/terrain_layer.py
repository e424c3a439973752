"""The static world in pictures: terrain, the global path's waypoints, the drone's map.

Shared by the episode picture (compose.record.plot), the animation and the gallery, so a
map looks the same everywhere. Terrain is drawn from the items' exact geometry (the
world's, protocol/terrain.py), filled grey; the global path as the waypoints the local
planner receives (ugv_planner/global_path.py), so a picture shows what the planner was
told to follow. :func:`draw_occupancy` takes an occupancy grid as an array plus its
geometry (origin and cell size), so any map message that carries those can be drawn;
:func:`draw_static` picks the layers: with ``global_path.map = "drone"`` and the drone's
maps at hand it draws the true terrain, the last map's occupied cells over it, and the
global path the planner plans on that map from the start (its first plan on the map as
it ended; a replan mid-way starts where the UGV was, so the drawn path is the one the
final map gives, not a record of each replan).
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

from protocol.maps import OccupancyMap, unpack_cells
from protocol.messages import PlanState, TrackList, VehicleState
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap, item_geometry, terrain_items, terrain_map
from ugv_planner.drone_path import DroneMapPlanner
from ugv_planner.global_path import NoGlobalPath, planned_scenario

__all__ = ["chosen_radius", "draw_global_path", "draw_occupancy", "draw_static",
           "draw_terrain", "drone_map_path", "planned_waypoints", "scenario_terrain"]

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


def drone_map_path(s: Scenario, m: OccupancyMap) -> tuple[tuple[float, float], ...]:
    """The global path :class:`~ugv_planner.drone_path.DroneMapPlanner` plans on map ``m``
    from the start (none when the map gives none or covers too little)."""
    planner = DroneMapPlanner(s)
    planner.see_map(m)
    tracks = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), source_tick=0, source_t=0.0)
    try:
        planner.plan(tracks, VehicleState(x=s.ugv.start[0], y=s.ugv.start[1]), 0, 0.0)
    except NoGlobalPath:
        return ()
    return planner.path


def draw_static(ax: Axes, s: Scenario, maps: Sequence[OccupancyMap] = ()) -> None:
    """Terrain, the drone's last map (if any) and the global path (module docstring)."""
    if s.terrain.empty:
        draw_global_path(ax, s.ugv.start, s.waypoints)
        return
    terrain = scenario_terrain(s)
    draw_terrain(ax, terrain)
    if s.global_path.map != "drone" or not maps:
        draw_global_path(ax, s.ugv.start, planned_waypoints(s, terrain))
        return
    m = maps[-1]
    shown = unpack_cells(m.occupied, m.shape) & unpack_cells(m.known, m.shape)
    # the map's cells are (i along x, j along y); the picture's rows run along y
    draw_occupancy(ax, shown.T, (m.origin[0], m.origin[1]), m.resolution,
                   label=f"drone's map (occupied, v{m.version})")
    draw_global_path(ax, s.ugv.start, drone_map_path(s, m))


def chosen_radius(plans: Sequence[PlanState]) -> str:
    """The r_ca the plan records carry, for a caption: ``""`` when none has one, else the
    radii in the order first used, with the last density they were chosen for."""
    radii = list(dict.fromkeys(p.critical_radius for p in plans if p.critical_radius > 0))
    if not radii:
        return ""
    text = "r_ca " + " -> ".join(f"{r:g}" for r in radii) + " m"
    density = next((p.density for p in reversed(plans) if p.density >= 0), None)
    return text if density is None else f"{text} (density {density:.3f}/m²)"
