"""Static terrain in the truth: the UGV's swept body against it, and obstacles bouncing off it.

Collision: the UGV's body swept over a frame (its centre's straight move from a to b,
as ``world_sim.collision`` interpolates it) touches an item when the segment comes closer
than ``radius + ugv.radius`` to the item's core (protocol/terrain.py): exact for discs,
walls and polygons, judged with shapely on the items an STR-tree puts near the move.

Obstacles (Sec. II-B) stay in free space. The paper mirrors a trajectory at the map's
border "like the snake game"; at terrain we apply the same rule where the border is not
straight: when a segment's centre comes within ``r_obstacle`` of an item (or of the
border), the segment is cut at that instant and the rest of it is reflected in the
tangent line there, velocity and acceleration alike: v' = v - 2 (v·n) n, a' = a - 2 (a·n) n,
with n the unit normal from the item's nearest point. A reflection preserves |v| and |a|,
so the rest of the segment keeps Eqs. (3)-(4) (v'(t) is the reflection of the uncut
v(t)); only the normal component of the velocity flips at the instant of contact, as it
does at the border. On a straight side this is exactly the border's fold, so with
terrain the border is one more item and the box fold is not applied on top. Contact is
found on a grid of ``CONTACT_STEP`` s and refined by bisection on the signed gap, so a
centre is never inside an inflated item at any time; no random draw is made, so the
obstacles' seeded streams stay what they are.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Point
from shapely.strtree import STRtree

from protocol.terrain import TerrainItem, item_geometry
from world_sim import terrain_loops
from world_sim.terrain_bounds import MARGIN, TerrainBounds

__all__ = ["BISECT_STEPS", "CONTACT_STEP", "MAX_BOUNCES", "StaticTerrain"]

FloatArray = NDArray[np.float64]

CONTACT_STEP = 0.01
"""Grid (s) on which a segment is searched for its first contact before bisection."""
MAX_BOUNCES = 32
"""Reflections within one drawn segment before the obstacle stops for the rest of it
(a centre wedged between items that keep sending it back)."""
BISECT_STEPS = 40
"""Bisection steps on the contact time: a 3 s segment is resolved to ~3e-12 s."""


class StaticTerrain:
    """The items of a scenario's terrain, indexed for distance queries (m)."""

    def __init__(self, items: tuple[TerrainItem, ...], width: float, height: float) -> None:
        pairs = [item_geometry(i) for i in items]
        self.ids = tuple(i.id for i in items)
        self.cores = np.array([c for c, _ in pairs], dtype=object)
        self.radii = np.array([r for _, r in pairs], dtype=np.float64)
        self.size = (width, height)
        self._tree = STRtree(list(self.cores))
        self._reach = float(self.radii.max()) if items else 0.0
        self.bounds = TerrainBounds(items)
        """The items' edges as arrays, for the numpy and compiled inside tests."""

    def swept_contact(self, a: tuple[float, float], b: tuple[float, float],
                      robot_radius: float) -> tuple[str, float] | None:
        """The item the body touches moving from ``a`` to ``b`` and its gap (m, < 0)."""
        move = LineString([a, b]) if a != b else Point(a)
        near = self._tree.query(move, predicate="dwithin", distance=self._reach + robot_radius)
        if not near.size:
            return None
        gaps = shapely.distance(self.cores[near], move) - self.radii[near] - robot_radius
        j = int(np.argmin(gaps))
        return (self.ids[near[j]], float(gaps[j])) if gaps[j] < 0.0 else None

    def gaps(self, points: FloatArray, clearance: float) -> FloatArray:
        """Signed gap (m) of each centre ``(k, 2)`` to the nearest item or border side,
        less ``clearance`` (a body's radius): < 0 means inside."""
        w, h = self.size
        x, y = points[:, 0], points[:, 1]
        out: FloatArray = np.minimum.reduce([x, w - x, y, h - y]) - clearance
        if not self.ids:
            return out
        pts: NDArray[np.object_] = np.asarray(shapely.points(points), dtype=object)
        window = shapely.envelope(shapely.multipoints(pts))  # a point when there is one
        near = self._tree.query(window, predicate="dwithin", distance=self._reach + clearance)
        if near.size:
            d = shapely.distance(self.cores[near][:, None], pts[None, :])
            out = np.minimum(out, (d - self.radii[near][:, None]).min(axis=0) - clearance)
        return out

    def inside(self, points: FloatArray, clearance: float) -> NDArray[np.bool_]:
        """Whether each centre ``(k, 2)`` is inside: ``gaps(points, clearance) <= 0``, the
        same answers, with shapely asked only where numpy's gap is within ``MARGIN``."""
        w, h = self.size
        x, y = points[:, 0], points[:, 1]
        out: NDArray[np.bool_] = np.minimum.reduce([x, w - x, y, h - y]) - clearance <= 0.0
        if not self.ids:
            return out
        if terrain_loops.compiled():
            state = self.bounds.classify(points, clearance)
            out |= state == terrain_loops.INSIDE
            left = np.flatnonzero(~out & (state == terrain_loops.UNSURE))
            if left.size:
                out[left] = self.gaps(points[left], clearance) <= 0.0
            return out
        gaps, item = self.bounds.pair_gaps(points, clearance)
        held, polygon = self.bounds.in_polygon(points)
        # inside a polygon's core the distance is 0, the gap -radius - clearance
        core = held & (-self.radii[polygon] - clearance <= -MARGIN)
        out |= (gaps <= -MARGIN).any(axis=1) | core.any(axis=1)
        unsure, unheld = ~out[:, None] & (np.abs(gaps) < MARGIN), ~out[:, None] & held
        rows = np.flatnonzero(unsure.any(axis=1) | unheld.any(axis=1))
        if rows.size:
            near = np.union1d(item[unsure.any(axis=0)], polygon[unheld.any(axis=0)])
            out[rows] = self._exact(points[rows], clearance, near)
        return out

    def settle(self, p: FloatArray, clearance: float, unsure: NDArray[np.intp]) -> bool:
        """``gaps(p) <= 0`` for one centre the compiled loop left unsettled: the border and
        shapely's gap to the ``unsure`` items (every other item is surely positive)."""
        w, h = self.size
        x, y = float(p[0]), float(p[1])
        if min(x, w - x, y, h - y) - clearance <= 0.0:
            return True
        return bool(unsure.size) and bool(self._exact(p[None, :], clearance, unsure)[0])

    def _exact(self, points: FloatArray, clearance: float,
               near: NDArray[np.intp]) -> NDArray[np.bool_]:
        # shapely's gap to the items numpy could not settle; every other item of ``gaps``
        # is surely positive there, and min(x_i) - c <= 0 iff some x_i - c <= 0 (rounding
        # is monotone), so this is ``gaps(points) <= 0`` bit for bit
        pts: NDArray[np.object_] = np.asarray(shapely.points(points), dtype=object)
        d = shapely.distance(self.cores[near][:, None], pts[None, :])
        inside: NDArray[np.bool_] = np.any((d - self.radii[near][:, None]) - clearance <= 0.0,
                                           axis=0)
        return inside

    def normal(self, p: FloatArray, clearance: float) -> FloatArray:
        """Unit normal at ``p`` pointing away from the nearest item or border side."""
        w, h = self.size
        sides = ((p[0], (1.0, 0.0)), (w - p[0], (-1.0, 0.0)), (p[1], (0.0, 1.0)),
                 (h - p[1], (0.0, -1.0)))
        gap, n = min(sides, key=lambda s: s[0])
        if self.ids:
            here = Point(p)
            d = shapely.distance(self.cores, here) - self.radii
            j = int(np.argmin(d))
            if d[j] < gap:
                q = shapely.get_coordinates(shapely.shortest_line(self.cores[j], here))[0]
                away = p - q
                length = math.hypot(away[0], away[1])
                if length > 0.0:
                    unit: FloatArray = away / length
                    return unit
        return np.array(n, dtype=np.float64)
