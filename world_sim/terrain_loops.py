"""The inside-terrain test of world_sim/terrain_bounds.py as one compiled loop (numba,
the ``fast`` extra): each centre against each item whose box it is in, edge by edge.

Its distances are double precision as numpy's and shapely's are, so within the same
``MARGIN`` of a zero gap it says "unsure" and the caller asks shapely; it never decides
a centre that close, so compiled or not, and whatever order it sums in, every answer is
shapely's. Without numba, :func:`classify_loops` is not used (a Python loop over every
edge would be slower than the array form).
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from protocol.compiled import compile_loop

__all__ = ["INSIDE", "OUTSIDE", "UNSURE", "bisect_compiled", "classify", "compiled"]

OUTSIDE, INSIDE, UNSURE = 0, 1, 2

F = TypeVar("F", bound=Callable[..., Any])


def classify_loops(points: NDArray[np.float64], item_lo: NDArray[np.float64],
                   item_hi: NDArray[np.float64], a: NDArray[np.float64],
                   b: NDArray[np.float64], first: NDArray[np.int64],
                   radii: NDArray[np.float64], polygon: NDArray[np.bool_],
                   clearance: float, margin: float, out: NDArray[np.int8]) -> None:
    """``out[k]``: INSIDE when some item's gap is <= -margin, else UNSURE when some gap is
    within margin of zero, else OUTSIDE (every gap >= margin; the border is the caller's)."""
    unsure = np.empty(radii.shape[0], dtype=np.int64)
    for k in range(points.shape[0]):
        out[k] = point_loops(points[k, 0], points[k, 1], item_lo, item_hi, a, b, first, radii,
                             polygon, clearance, margin, unsure)[0]


def point_loops(px: float, py: float, item_lo: NDArray[np.float64],
                item_hi: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64],
                first: NDArray[np.int64], radii: NDArray[np.float64],
                polygon: NDArray[np.bool_], clearance: float, margin: float,
                unsure: NDArray[np.int64]) -> tuple[int, int]:
    """One centre: its state and how many items (listed first in ``unsure``) are within
    margin of a zero gap."""
    grow = clearance + 2.0 * margin
    state, count = OUTSIDE, 0
    for j in range(radii.shape[0]):
        reach = radii[j] + grow
        if (px < item_lo[j, 0] - reach or px > item_hi[j, 0] + reach
                or py < item_lo[j, 1] - reach or py > item_hi[j, 1] + reach):
            continue  # farther than reach from the core's box: gap >= 2 margin
        nearest, crossings = math.inf, 0
        for e in range(first[j], first[j + 1]):
            ax, ay, bx, by = a[e, 0], a[e, 1], b[e, 0], b[e, 1]
            dx, dy = bx - ax, by - ay
            length2 = dx * dx + dy * dy
            t = 0.0
            if length2 > 0.0:  # t = clip((p - a)·(b - a) / |b - a|², 0, 1)
                t = min(max(((px - ax) * dx + (py - ay) * dy) / length2, 0.0), 1.0)
            ox, oy = px - ax - t * dx, py - ay - t * dy
            nearest = min(nearest, math.sqrt(ox * ox + oy * oy))
            if (ay > py) != (by > py) and px < dx * (py - ay) / dy + ax:
                crossings += 1  # even-odd rule (the ring of a polygon)
        if polygon[j] and crossings % 2 == 1:
            nearest = 0.0
        gap = nearest - radii[j] - clearance
        if gap <= -margin:
            return INSIDE, 0
        if gap < margin:
            state = UNSURE
            unsure[count] = j
            count += 1
    return state, count


def bisect_loops(t0: float, p0: NDArray[np.float64], v0: NDArray[np.float64],
                 acc: NDArray[np.float64], lo: float, hi: float, steps: int, width: float,
                 height: float, item_lo: NDArray[np.float64], item_hi: NDArray[np.float64],
                 a: NDArray[np.float64], b: NDArray[np.float64], first: NDArray[np.int64],
                 radii: NDArray[np.float64], polygon: NDArray[np.bool_], clearance: float,
                 margin: float, unsure: NDArray[np.int64]) -> tuple[float, float, int, int]:
    """Up to ``steps`` halvings of [lo, hi] (hi inside, lo free) at centres p(mid) of the
    segment; it stops before a midpoint it cannot settle: (lo, hi, halvings done, unsure
    items listed in ``unsure``; 0 when all were done)."""
    for s in range(steps):
        mid = 0.5 * (lo + hi)
        tau = mid - t0
        px = p0[0] + tau * (v0[0] + 0.5 * tau * acc[0])
        py = p0[1] + tau * (v0[1] + 0.5 * tau * acc[1])
        border = min(min(px, width - px), min(py, height - py)) - clearance
        if border <= -margin:
            hi = mid
            continue
        state, count = point_loops(px, py, item_lo, item_hi, a, b, first, radii, polygon,
                                   clearance, margin, unsure)
        if state == INSIDE:
            hi = mid
        elif state == UNSURE or border < margin:
            return lo, hi, s, count
        else:
            lo = mid
    return lo, hi, steps, 0


@dataclass(frozen=True, slots=True)
class _Loops:
    """The three loops, compiled and calling each other compiled, or as plain Python."""

    point: Callable[..., tuple[int, int]]
    classify: Callable[..., None]
    bisect: Callable[..., tuple[float, float, int, int]]
    compiled: bool
    """Whether numba compiled them (it is installed)."""


def _calling(caller: F, point: Callable[..., tuple[int, int]]) -> F:
    """``caller``'s code over a copy of this module's globals in which ``point_loops`` is
    ``point``: numba compiles the callee a loop names there, so the compiled caller calls
    the compiled point loop. (A closure would too, but numba keys a cached closure by its
    pickled cells, and a compiled callee pickles with a new id in every process: each
    process would compile and store the loop again.)"""
    return cast(F, types.FunctionType(caller.__code__, {**globals(), "point_loops": point},
                                      caller.__name__, caller.__defaults__))


def _loops_factory() -> _Loops:
    """The point loop compiled first, then the two loops that call it (numba compiles a
    callee before its caller)."""
    point, numba = compile_loop(point_loops)
    return _Loops(point, compile_loop(_calling(classify_loops, point))[0],
                  compile_loop(_calling(bisect_loops, point))[0], numba)


_loops = functools.cache(_loops_factory)
"""The loops, made on first use: importing numba (and the scipy it loads) waits until a
frame needs the terrain test."""


def compiled() -> bool:
    """Whether the loop runs compiled (numba installed)."""
    return _loops().compiled


def bisect_compiled(*args: Any) -> Any:
    """:func:`bisect_loops`, compiled."""
    return _loops().bisect(*args)


def classify(points: NDArray[np.float64], item_lo: NDArray[np.float64],
             item_hi: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64],
             first: NDArray[np.int64], radii: NDArray[np.float64], polygon: NDArray[np.bool_],
             clearance: float, margin: float) -> NDArray[np.int8]:
    """OUTSIDE, INSIDE or UNSURE for each centre ``(k, 2)`` (the compiled loop)."""
    out = np.empty(points.shape[0], dtype=np.int8)
    _loops().classify(np.ascontiguousarray(points, dtype=np.float64), item_lo, item_hi, a, b,
                      first, radii, polygon, float(clearance), float(margin), out)
    return out
