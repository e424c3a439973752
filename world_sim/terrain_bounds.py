"""Which centres are inside inflated terrain, decided in numpy where the answer is certain.

An obstacle's contact search (world_sim/bounce.py) asks, for a few hundred centres at a
time and then one by one while it bisects, whether ``gap <= 0`` (world_sim/terrain.py's
signed gap, shapely's distance to each item's core). The answer is all it reads, so
:class:`TerrainBounds` computes the same distance in numpy (point to segment over every
edge of each core, with an even-odd test for a polygon's interior) and trusts it where
it is farther than :data:`MARGIN` from zero: both are double-precision distances on a map
of metres, they differ by ulps, far less than the margin. Only the few centres inside
the margin are handed to shapely, so every answer, and every contact time, stays the one
shapely's gap gives, to the last bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from protocol.terrain import TerrainItem
from world_sim.terrain_loops import classify

__all__ = ["MARGIN", "TerrainBounds"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MARGIN = 1e-10
"""Band (m) around a zero gap in which the numpy distance is not trusted and shapely's is
asked instead; the two differ by ~1e-15 m on coordinates of tens of metres."""


def _edges(item: TerrainItem) -> tuple[FloatArray, FloatArray]:
    """Start and end ``(e, 2)`` of each edge of the item's core (a disc: one point)."""
    xy = np.asarray(item.points, dtype=np.float64).reshape(-1, 2)
    if item.kind == "disc":
        return xy[:1], xy[:1]
    if item.kind == "polygon":
        return xy, np.roll(xy, -1, axis=0)
    return xy[:-1], xy[1:]


class TerrainBounds:
    """Every item's edges as flat arrays with their boxes, for numpy gaps to many centres."""

    def __init__(self, items: tuple[TerrainItem, ...]) -> None:
        pairs = [_edges(i) for i in items]
        counts = [len(a) for a, _ in pairs]
        self.a = np.concatenate([a for a, _ in pairs]) if items else np.empty((0, 2))
        self.b = np.concatenate([b for _, b in pairs]) if items else np.empty((0, 2))
        self.item = np.repeat(np.arange(len(items)), counts)
        """The item each edge belongs to."""
        self.radii = np.array([i.radius for i in items], dtype=np.float64)
        reach = self.radii[self.item][:, None]
        self.lo = np.minimum(self.a, self.b) - reach
        self.hi = np.maximum(self.a, self.b) + reach
        """Each edge's box grown by its item's radius: no centre outside it is nearer."""
        self.polygons = [(j, a, b) for j, (i, (a, b)) in enumerate(zip(items, pairs, strict=True))
                         if i.kind == "polygon"]
        rings = [a for _, a, _ in self.polygons]
        self.polygon_lo = np.array([a.min(axis=0) for a in rings]).reshape(-1, 2)
        self.polygon_hi = np.array([a.max(axis=0) for a in rings]).reshape(-1, 2)
        self.d = self.b - self.a
        self.length2 = np.einsum("ij,ij->i", self.d, self.d)
        cores = [np.asarray(i.points, dtype=np.float64).reshape(-1, 2) for i in items]
        self.item_lo = np.array([c.min(axis=0) for c in cores]).reshape(-1, 2)
        self.item_hi = np.array([c.max(axis=0) for c in cores]).reshape(-1, 2)
        self.edge_start = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
        """Item j's edges are ``edge_start[j]:edge_start[j + 1]`` (for the compiled loop)."""
        self.is_polygon = np.array([i.kind == "polygon" for i in items], dtype=bool)

    def classify(self, points: FloatArray, clearance: float) -> NDArray[np.int8]:
        """OUTSIDE, INSIDE or UNSURE per centre ``(k, 2)`` against the items alone (the
        compiled loop of world_sim/terrain_loops.py)."""
        return classify(points, self.item_lo, self.item_hi, self.a, self.b, self.edge_start,
                        self.radii, self.is_polygon, clearance, MARGIN)

    def pair_gaps(self, points: FloatArray,
                  clearance: float) -> tuple[FloatArray, NDArray[np.intp]]:
        """Gaps ``(k, e)`` of each centre to the inflated cores of the ``e`` items whose
        edges come near the centres' box (m, numpy), and those items' indices."""
        grow = clearance + 2.0 * MARGIN
        lo, hi = points.min(axis=0) - grow, points.max(axis=0) + grow
        near = np.flatnonzero(np.all((self.lo <= hi) & (self.hi >= lo), axis=1))
        a, d, length2 = self.a[near], self.d[near], self.length2[near]
        rel = points[:, None, :] - a[None, :, :]
        # t = clip((p - a)·(b - a) / |b - a|², 0, 1), 0 for a point (a disc's centre)
        dot = np.einsum("kej,ej->ke", rel, d)
        t = np.clip(dot / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)
        off = rel - t[..., None] * d[None, :, :]
        item = self.item[near]
        gaps: FloatArray = np.sqrt(np.einsum("kej,kej->ke", off, off)) - self.radii[item]
        return gaps - clearance, item

    def in_polygon(self, points: FloatArray) -> tuple[BoolArray, NDArray[np.intp]]:
        """Even-odd rule ``(k, m)``: whether each centre is inside each polygon core whose
        box holds some of them, and those polygons' item indices."""
        lo, hi = points.min(axis=0), points.max(axis=0)
        rows, ids = [], []
        hit = np.all((self.polygon_lo <= hi) & (self.polygon_hi >= lo), axis=1)
        for m in np.flatnonzero(hit):
            j, a, b = self.polygons[m]
            rows.append(_even_odd(points, a, b))
            ids.append(j)
        if not rows:
            return np.zeros((points.shape[0], 0), dtype=bool), np.zeros(0, dtype=np.intp)
        return np.stack(rows, axis=1), np.array(ids, dtype=np.intp)


def _even_odd(points: FloatArray, a: FloatArray, b: FloatArray) -> BoolArray:
    px, py = points[:, 0, None], points[:, 1, None]
    ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    straddle = (ay > py) != (by > py)
    dy = np.where(by != ay, by - ay, 1.0)
    crossing = straddle & (px < (bx - ax) * (py - ay) / dy + ax)
    inside: BoolArray = crossing.sum(axis=1) % 2 == 1
    return inside
