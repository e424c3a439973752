"""The tracking metrics' per-pair costs of a dense frame as one loop, in the subset numba
compiles (uav_observer/metrics.py runs it compiled, or takes its array forms).

A dense frame's metrics need three (n, m) matrices over truth x tracks: the centre
distances, the assignment's cutoff costs and GOSPA's capped costs. Their array forms are
a dozen numpy calls on matrices of a hundred elements, where each call's overhead is
most of its cost; the loop makes them in one call. Each element is the same
subtraction, product, sum, square root and comparison as in the array forms (no fused
multiply-add: nothing here sums products in a BLAS), so the two give the same bits.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from protocol.compiled import lazy_loop

__all__ = ["disc_contains", "disc_contains_loops", "frame_costs", "frame_costs_loops",
           "pair_errors", "pair_errors_loops"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def frame_costs_loops(truth: FloatArray, estimates: FloatArray, cutoff: float, c: float
                      ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """For truth (n, >=2) and estimates (m, >=2) positions (m): the centre distances
    ``sqrt(dx^2 + dy^2)``, the cutoff costs (the distance, or beyond any set of real
    pairs past ``cutoff``: metrics._cutoff_cost) and ``min(d, c)^2`` (GOSPA, p = 2)."""
    n, m = truth.shape[0], estimates.shape[0]
    distance = np.empty((n, m))
    cutoff_cost = np.empty((n, m))
    capped = np.empty((n, m))
    beyond = cutoff * (min(n, m) + 1) + 1.0
    for i in range(n):
        for j in range(m):
            dx = truth[i, 0] - estimates[j, 0]
            dy = truth[i, 1] - estimates[j, 1]
            d = np.sqrt(dx * dx + dy * dy)
            distance[i, j] = d
            # np.where(d <= cutoff, d, beyond): a NaN distance is beyond
            cutoff_cost[i, j] = d if d <= cutoff else beyond
            # np.minimum(d, c): a NaN distance stays NaN
            e = c if d > c else d
            capped[i, j] = e * e
    return distance, cutoff_cost, capped


frame_costs = lazy_loop(frame_costs_loops)
"""``frame_costs()``: the loop compiled (and True), or the plain function (and False)
without numba."""


def pair_errors_loops(truth: FloatArray, estimates: FloatArray, rows: IntArray,
                      cols: IntArray, distance: FloatArray, cutoff: float
                      ) -> tuple[IntArray, IntArray, FloatArray]:
    """The solver's pairs (``rows``, ``cols``) within ``cutoff`` of each other by the
    ``distance`` matrix, and the sums of their squared errors of position and of
    velocity (2,): ``(truth - estimate)**2`` element by element, as metrics.py's array
    form makes them (numpy squares by one product), each (k, 2) table summed as numpy's
    ``.sum()`` sums a contiguous float64 array of at most 128 elements (a dense frame has
    at most 50 pairs): +0 plus, below 8 elements, each in turn, else eight running sums
    combined pairwise and then the rest (one block of numpy's pairwise summation)."""
    keep = np.empty(rows.size, dtype=np.bool_)
    k = 0
    for m in range(rows.size):
        # not (d > cutoff): a NaN distance is not within it
        keep[m] = distance[rows[m], cols[m]] <= cutoff
        k += 1 if keep[m] else 0
    truth_index, track_index = np.empty(k, dtype=np.int64), np.empty(k, dtype=np.int64)
    # the position and the velocity table of squares, each row by row as numpy lays it out
    squares = np.empty((2, 2 * k))
    k = 0
    for m in range(rows.size):
        if keep[m]:
            i, j = rows[m], cols[m]
            truth_index[k], track_index[k] = i, j
            for a in range(2):
                e = truth[i, a] - estimates[j, a]
                squares[0, 2 * k + a] = e * e
                e = truth[i, 2 + a] - estimates[j, 2 + a]
                squares[1, 2 * k + a] = e * e
            k += 1
    n, sums = 2 * k, np.zeros(2)
    if n > 128:
        raise ValueError("more than one block of numpy's pairwise sum")
    for row in range(2):
        a, total, i = squares[row], 0.0, 8
        if n < 8:
            for i in range(n):
                total += a[i]
        else:
            r = a[:8].copy()
            while i < n - n % 8:
                for j in range(8):
                    r[j] += a[i + j]
                i += 8
            total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
            while i < n:
                total += a[i]
                i += 1
        sums[row] += total  # numpy adds the pairwise sum to +0
    return truth_index, track_index, sums


pair_errors = lazy_loop(pair_errors_loops)
"""``pair_errors()``: the loop compiled (and True), or the plain function (and False)."""


def disc_contains_loops(points: FloatArray, x: float, y: float, r2: float) -> BoolArray:
    """footprint.py's ``Disc.contains`` for ``points`` (n, >=2): ``dx**2 + dy**2 <= r2``
    (numpy squares by one product)."""
    inside = np.empty(points.shape[0], dtype=np.bool_)
    for i in range(points.shape[0]):
        dx, dy = points[i, 0] - x, points[i, 1] - y
        inside[i] = dx * dx + dy * dy <= r2
    return inside


disc_contains = lazy_loop(disc_contains_loops)
"""``disc_contains()``: the loop compiled (and True), or the plain function (and False)."""
