"""The global path's grid search, with gaps narrower than a cell kept open.

A grid that keeps only the cells whose centre is outside the grown items shuts every gap
narrower than about a cell, between two items or an item and the map's border, and the
path detours round it (docs/results/global-path/ measures the paths against the
shortest). Here the search runs on the *loose* grid instead: the cells whose centre is
within half a cell's diagonal of free space, which every way through free space crosses.
A loose cell whose centre is inside the grown items (a *gap cell*) stands for a point of
its free part, and an edge from one for a straight line or a bend through the free part
of the two cells' shared side; both are looked for only when a path uses them, as a lazy
roadmap checks its edges: Dijkstra (scipy.sparse.csgraph), then the path's new gap cells
get their point or are shut (no free part), its new edges are checked or shut, and the
search repeats until a path needs nothing new. Each round shuts or settles something, so
it ends; the cells whose centre is free and the edges between them are taken as they
are, as in a plain grid.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, box
from shapely.geometry.base import BaseGeometry

if TYPE_CHECKING:
    from scipy.sparse import csr_matrix

__all__ = ["GapGrid", "neighbour_pairs"]

Point = tuple[float, float]


def neighbour_pairs(free: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Every 8-connected pair of free cells ``(ny, nx)``, as flat indices a < b, sorted."""
    ny, nx = free.shape
    index = np.arange(ny * nx).reshape(ny, nx)
    rows, cols = [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        x0, x1 = max(0, -dx), nx - max(0, dx)
        a = index[0:ny - dy, x0:x1].ravel()
        b = index[dy:ny, x0 + dx:x1 + dx].ravel()
        keep = free.ravel()[a] & free.ravel()[b]
        rows.append(a[keep])
        cols.append(b[keep])
    a, b = np.concatenate(rows), np.concatenate(cols)
    order = np.lexsort((b, a))
    return a[order], b[order]


class GapGrid:
    """The loose grid of one search: ``centres`` ``(ny, nx, 2)`` ``pitch`` apart, ``strict``
    the cells whose centre is outside ``blocked``, ``loose`` the cells within half a
    diagonal of free space."""

    def __init__(self, blocked: BaseGeometry, centres: NDArray[np.float64],
                 pitch: tuple[float, float], strict: NDArray[np.bool_],
                 loose: NDArray[np.bool_]) -> None:
        self._blocked = blocked
        self._pitch = pitch
        self._centres = centres.reshape(-1, 2)
        self.points = self._centres.copy()
        self._alive = (loose | strict).ravel().copy()
        self._settled = strict.ravel().copy()  # a strict cell stands for its centre
        self._a, self._b = neighbour_pairs(loose | strict)
        self._keys = self._a * self._alive.size + self._b
        """Each edge as one sorted number (the pairs are sorted by a, then b)."""
        self._edge_ok = strict.ravel()[self._a] & strict.ravel()[self._b]
        self._edge_shut = np.zeros(self._a.size, dtype=bool)
        self._vias: dict[tuple[int, int], Point] = {}
        self.rounds = 0
        rows = np.concatenate((self._a, self._b))
        order = np.lexsort((np.concatenate((self._b, self._a)), rows))
        self._slot = np.concatenate((np.arange(self._a.size),) * 2)[order]  # entry -> edge
        self._indices = np.concatenate((self._b, self._a))[order]
        self._indptr = np.concatenate(([0], np.cumsum(np.bincount(rows, minlength=strict.size))))

    def path(self, a: int, b: int, limit: int = 10_000) -> list[Point] | None:
        """The points from cell ``a`` to cell ``b`` (vias included), or None."""
        from scipy.sparse.csgraph import dijkstra

        for self.rounds in range(1, limit + 1):
            dist, pred = dijkstra(self._graph(), indices=a, return_predecessors=True)
            if not math.isfinite(dist[b]):
                return None
            cells = [b]
            while cells[-1] != a:
                cells.append(int(pred[cells[-1]]))
            cells.reverse()
            if self._settle(cells):
                return self._points(cells)
        raise RuntimeError(f"the gap search did not settle in {limit} rounds")

    def _graph(self) -> csr_matrix:
        """The graph as it stands: the structure built once, a shut edge (or one to a shut
        cell) weighing inf, which Dijkstra never takes."""
        from scipy import sparse  # scipy loads only when a global path is planned

        w = np.hypot(*(self.points[self._b] - self.points[self._a]).T)
        w[self._edge_shut | ~self._alive[self._a] | ~self._alive[self._b]] = np.inf
        n = self._alive.size
        return sparse.csr_matrix((w[self._slot], self._indices, self._indptr), shape=(n, n))

    def _settle(self, cells: list[int]) -> bool:
        """Settle the path's new cells and edges; whether it needed nothing new."""
        fresh = [k for k in cells if not self._settled[k]]
        for k in fresh:
            self._settle_cell(k)
        calm = not fresh
        u, v = np.asarray(cells[:-1], dtype=np.int64), np.asarray(cells[1:], dtype=np.int64)
        edges = np.searchsorted(self._keys, np.minimum(u, v) * self._alive.size
                                + np.maximum(u, v))
        for i in np.flatnonzero(~self._edge_ok[edges]):
            calm = False
            self._settle_edge(int(edges[i]), cells[i], cells[i + 1])
        return calm

    def _cell_box(self, k: int) -> BaseGeometry:
        x, y = self._centre(k)
        hx, hy = 0.5 * self._pitch[0], 0.5 * self._pitch[1]
        return box(x - hx, y - hy, x + hx, y + hy)

    def _centre(self, k: int) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self._centres[k]
        return out

    def _settle_cell(self, k: int) -> None:
        """A gap cell's point: the centroid of the largest free part of the cell, or the
        part's point on surface where the centroid is outside it; shut if none."""
        self._settled[k] = True
        cell = self._cell_box(k)
        part = cell.difference(shapely.clip_by_rect(self._blocked, *cell.bounds))
        pieces = [p for p in shapely.get_parts(part) if p.area > 0.0]
        if not pieces:
            self._alive[k] = False
            return
        piece = max(pieces, key=lambda p: p.area)
        inner = piece.centroid if piece.contains(piece.centroid) else piece.point_on_surface()
        self.points[k] = (inner.x, inner.y)

    def _settle_edge(self, e: int, u: int, v: int) -> None:
        """An edge with an off-centre end: straight where its line is outside ``blocked``,
        else bent through the shortest free point of the shared side's free part (each
        interval's middle, or the shared corner); else shut."""
        self._edge_ok[e] = True
        p, q = tuple(self.points[u]), tuple(self.points[v])
        if not self._blocked.intersects(LineString([p, q])):
            return
        best, length = None, math.inf
        for via in self._side_points(u, v):
            d = math.dist(p, via) + math.dist(via, q)
            if d < length and not self._blocked.intersects(LineString([p, via, q])):
                best, length = via, d
        if best is None:
            self._edge_shut[e] = True
        else:
            self._vias[u, v] = self._vias[v, u] = best

    def _side_points(self, u: int, v: int) -> list[Point]:
        cu, cv = self._centre(u), self._centre(v)
        mid, step = 0.5 * (cu + cv), np.sign(cv - cu)
        if step.all():  # diagonal neighbours share a corner
            corner = (float(mid[0]), float(mid[1]))
            return [] if self._blocked.intersects(shapely.Point(corner)) else [corner]
        along = (step == 0) * 0.5 * np.asarray(self._pitch)
        free = LineString([mid - along, mid + along]).difference(self._blocked)
        out = []
        for piece in shapely.get_parts(free):
            if piece.length > 0:
                m = piece.interpolate(0.5, normalized=True)
                out.append((float(m.x), float(m.y)))
        return out

    def _points(self, cells: list[int]) -> list[Point]:
        out: list[Point] = []
        for u, v in itertools.pairwise(cells):
            out.append((float(self.points[u, 0]), float(self.points[u, 1])))
            if (u, v) in self._vias:
                out.append(self._vias[u, v])
        out.append((float(self.points[cells[-1], 0]), float(self.points[cells[-1], 1])))
        return out
