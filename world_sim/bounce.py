"""Obstacle segments cut and reflected at static terrain (world_sim/terrain.py's rule).

:class:`TerrainBounce` turns one drawn segment (world_sim/trajectory.py) into the chain
the obstacle really follows: pieces that end where the centre meets an item (or the
border) at the obstacle's radius, each next piece the rest reflected in the tangent line.
"""

from __future__ import annotations

import math

import numpy as np

from protocol.scenario import Scenario
from protocol.terrain import terrain_items
from world_sim import terrain_loops
from world_sim.terrain import BISECT_STEPS, CONTACT_STEP, MAX_BOUNCES, FloatArray, StaticTerrain
from world_sim.terrain_bounds import MARGIN
from world_sim.trajectory import Segment

__all__ = ["BISECT_CHUNK", "TerrainBounce"]

BISECT_CHUNK = 5
"""Halvings of a contact's bisection judged per call (2^5 - 1 = 31 midpoints)."""


def _at(seg: Segment, t: float) -> tuple[FloatArray, FloatArray]:
    # p = p0 + v0 τ + a τ² / 2,  v = v0 + a τ
    tau = t - seg.t0
    return seg.p0 + tau * (seg.v0 + 0.5 * tau * seg.a), seg.v0 + tau * seg.a


def _reflect(u: FloatArray, n: FloatArray) -> FloatArray:
    # u' = u - 2 (u·n) n
    out: FloatArray = u - 2.0 * float(u @ n) * n
    return out


class TerrainBounce:
    """Cuts and reflects segments for obstacles of radius ``radius`` (m)."""

    def __init__(self, scenario: Scenario) -> None:
        m = scenario.map
        self.terrain = StaticTerrain(terrain_items(scenario.terrain, scenario.seed,
                                                   m.width, m.height), m.width, m.height)
        self.radius = scenario.obstacles.radius

    def is_free(self, p: FloatArray) -> bool:
        """Whether a centre at ``p`` keeps the obstacle's body out of terrain."""
        return not bool(self.terrain.inside(p[None, :], self.radius)[0])

    def split(self, seg: Segment) -> list[Segment]:
        """The pieces the obstacle follows over ``[seg.t0, seg.t1)``."""
        out: list[Segment] = []
        for _ in range(MAX_BOUNCES):
            tc = self._first_contact(seg)
            if tc is None:
                out.append(seg)
                return out
            pc, vc = _at(seg, tc)
            n = self.terrain.normal(pc, self.radius)
            if tc > seg.t0:
                out.append(Segment(seg.t0, tc, seg.p0, seg.v0, seg.a, vc))
            v, a = _reflect(vc, n), _reflect(seg.a, n)
            # the rest, reflected: v'(t1) = R v(t1), so |v'| <= V as |v| is (Eq. 3)
            seg = Segment(tc, seg.t1, pc, v, a, v + a * (seg.t1 - tc))
        zero = np.zeros(2)
        out.append(Segment(seg.t0, seg.t1, seg.p0, zero, zero, zero))
        return out

    def _first_contact(self, seg: Segment) -> float | None:
        """The last free instant before the body first meets terrain in (t0, t1], by grid
        then bisection (t0 itself when it heads in from there); None if it never does."""
        steps = max(1, math.ceil((seg.t1 - seg.t0) / CONTACT_STEP))
        times = np.linspace(seg.t0, seg.t1, steps + 1)[1:]
        tau = (times - seg.t0)[:, None]
        points = seg.p0 + tau * (seg.v0 + 0.5 * tau * seg.a)
        inside = np.flatnonzero(self.terrain.inside(points, self.radius))
        if not inside.size:
            return None
        k = int(inside[0])
        lo, hi = (seg.t0 if k == 0 else float(times[k - 1])), float(times[k])
        if terrain_loops.compiled():
            return self._bisect_compiled(seg, lo, hi)
        return self._bisect(seg, lo, hi)

    def _bisect_compiled(self, seg: Segment, lo: float, hi: float) -> float:
        """``BISECT_STEPS`` halvings of [lo, hi] in the compiled loop, which hands back
        each midpoint it cannot settle; that one is judged here (the centre as ``_at``
        computes it, shapely's gap) and the loop goes on: the same halvings."""
        t, b = self.terrain, self.terrain.bounds
        left, w, h = BISECT_STEPS, *t.size
        unsure = np.empty(len(t.ids), dtype=np.int64)
        while left:
            lo, hi, done, count = terrain_loops.bisect_compiled(
                float(seg.t0), seg.p0, seg.v0, seg.a, lo, hi, left, w, h, b.item_lo, b.item_hi,
                b.a, b.b, b.edge_start, b.radii, b.is_polygon, self.radius, MARGIN, unsure)
            left -= done
            if not left:
                break
            mid = 0.5 * (lo + hi)
            if t.settle(_at(seg, mid)[0], self.radius, unsure[:count].astype(np.intp)):
                hi = mid
            else:
                lo = mid
            left -= 1
        return lo

    def _bisect(self, seg: Segment, lo: float, hi: float) -> float:
        """``BISECT_STEPS`` halvings of [lo, hi] keeping ``lo`` free and ``hi`` inside.

        The midpoints of the next ``BISECT_CHUNK`` halvings, every branch of them, are
        judged in one call and the halvings then walked through them: the same midpoints
        (each ``0.5 * (lo + hi)`` of the same floats) and the same answers as one at a
        time, so the same contact time to the last bit.
        """
        left = BISECT_STEPS
        while left:
            depth = min(BISECT_CHUNK, left)
            intervals, mids = [(lo, hi)], []
            for _ in range(depth):  # heap order: node i's halves are 2i + 1 and 2i + 2
                halves = []
                for a, b in intervals:
                    mid = 0.5 * (a + b)
                    mids.append(mid)
                    halves += [(a, mid), (mid, b)]
                intervals = halves
            tau = (np.array(mids) - seg.t0)[:, None]
            inside = self.terrain.inside(seg.p0 + tau * (seg.v0 + 0.5 * tau * seg.a),
                                         self.radius)
            node = 0
            for _ in range(depth):
                if inside[node]:
                    hi, node = mids[node], 2 * node + 1
                else:
                    lo, node = mids[node], 2 * node + 2
            left -= depth
        return lo
