"""The tracker's frame on packed tracks, as loops numba compiles (kalman_kernel.py loads
them): predict, and update -> initiate -> delete-rules in one call.

A :class:`~uav_observer.tracks.TrackSet` from :meth:`~uav_observer.tracks.TrackSet.from_packed`
holds a track's floats ``x | P | z | radius`` in one row of one block and its counters
``ids | hits | history | misses | age`` in one row of another, so a stage reads and writes
whole rows; the loops do each stage's arithmetic as :mod:`kalman_loops` does (the same
products, summed in the same order), so the tracks are the same to the bit.

These loops call kalman_loops.py's ``_joseph`` and ``_popcount``, and numba checks a cached
loop against its own file only: after editing those, delete this module's cached
``*.nbi``/``*.nbc`` too.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from protocol.compiled import compile_loop, fma
from uav_observer.kalman_loops import _joseph, _popcount

__all__ = ["gated_problem_loops", "predict_gate_loops", "predict_packed_loops",
           "update_initiate_loops"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def predict_packed_loops(floats: FloatArray, F: FloatArray, Q: FloatArray) -> FloatArray:
    """The floats block with each track's ``x`` and ``P`` replaced by ``F x`` and
    ``F P F^T + Q`` (kalman_loops.py's ``predict_loops``, row by row)."""
    n, d = floats.shape[0], F.shape[0]
    out = floats.copy()
    FP = np.empty((d, d))
    for t in range(n):
        for i in range(d):
            acc = 0.0
            for k in range(d):
                acc = fma(floats[t, k], F[i, k], acc)
            out[t, i] = acc
        for i in range(d):
            for j in range(d):
                acc = 0.0
                for k in range(d):
                    acc = fma(F[i, k], floats[t, d + k * d + j], acc)
                FP[i, j] = acc
        for i in range(d):
            for j in range(d):
                acc = 0.0
                for k in range(d):
                    acc = fma(FP[i, k], F[j, k], acc)
                out[t, d + i * d + j] = acc + Q[i, j]
    return out


# called from the compiled loop, so compiled before its first call
_predict_packed = compile_loop(predict_packed_loops)[0]


def _new_tracks(positions: FloatArray, radii: FloatArray, taken: BoolArray, P0: FloatArray,
                first_id: int, floats: FloatArray, ints: IntArray, start: int) -> None:
    """Rows ``start`` on: a tentative track at each detection no track took (initiate.py's
    ``OnePointInitiator``), ids from ``first_id`` up, at rest with the prior ``P0``."""
    d = P0.shape[0]
    row = start
    for j in range(positions.shape[0]):
        if taken[j]:
            continue
        floats[row, :] = 0.0
        floats[row, 0], floats[row, 1] = positions[j, 0], positions[j, 1]
        for i in range(d):
            for k in range(d):
                floats[row, d + i * d + k] = P0[i, k]
        floats[row, d + d * d], floats[row, d + d * d + 1] = positions[j, 0], positions[j, 1]
        floats[row, d + d * d + 2] = radii[j]
        ints[row, 0], ints[row, 1], ints[row, 2] = first_id + row - start, 1, 1
        ints[row, 3], ints[row, 4] = 0, 1
        row += 1


_new_tracks = compile_loop(_new_tracks)[0]


def _record(floats: FloatArray, ints: IntArray, confirmed: BoolArray, hit: BoolArray,
            any_hit: bool, confirm_window: int, confirm_hits: int, out_floats: FloatArray,
            out_ints: IntArray, out_confirmed: BoolArray) -> None:
    """Every old track's hit or miss (kalman_loops.py's ``update_loops``): its counters,
    its confirmation and, when any track got a detection, the radius's running mean's
    term for a track without one (which adds 0)."""
    w = floats.shape[1]
    window_mask = (1 << confirm_window) - 1
    for t in range(floats.shape[0]):
        hits = ints[t, 1] + (1 if hit[t] else 0)
        if any_hit:
            radius = floats[t, w - 1]
            out_floats[t, w - 1] = radius + (radius - radius) / hits
        history = ((ints[t, 2] << 1) | (1 if hit[t] else 0)) & window_mask
        out_ints[t, 0], out_ints[t, 1], out_ints[t, 2] = ints[t, 0], hits, history
        out_ints[t, 3] = 0 if hit[t] else ints[t, 3] + 1
        out_ints[t, 4] = ints[t, 4] + 1
        out_confirmed[t] = confirmed[t] or _popcount(history) >= confirm_hits


_record = compile_loop(_record)[0]


def _update_rows(floats: FloatArray, rows: IntArray, cols: IntArray, positions: FloatArray,
                 P0: FloatArray, r_diagonal: bool, out_floats: FloatArray,
                 hit: BoolArray) -> None:
    """The Kalman update of the tracks ``rows`` with the detections ``cols`` into
    ``out_floats`` (kalman_loops.py's ``update_loops``; R is ``P0``'s position block),
    and which tracks got one."""
    d = P0.shape[0]
    R = P0[:2, :2]
    x, P, x_out, P_out = np.empty(d), np.empty((d, d)), np.empty(d), np.empty((d, d))
    scratch, z = np.empty((3, d, max(d, 4))), np.empty(2)
    for k in range(rows.size):
        t = rows[k]
        hit[t] = True
        z[0], z[1] = positions[cols[k], 0], positions[cols[k], 1]
        for i in range(d):
            x[i] = floats[t, i]
            for j in range(d):
                P[i, j] = floats[t, d + i * d + j]
        _joseph(x, P, z, R, r_diagonal, x_out, P_out, scratch)
        for i in range(d):
            out_floats[t, i] = x_out[i]
            for j in range(d):
                out_floats[t, d + i * d + j] = P_out[i, j]
        out_floats[t, d + d * d], out_floats[t, d + d * d + 1] = z[0], z[1]


_update_rows = compile_loop(_update_rows)[0]


def _doomed(floats: FloatArray, ints: IntArray, confirmed: BoolArray, d: int,
            confirm_window: int, confirm_hits: int, delete_misses: int, trace_bound: float
            ) -> tuple[BoolArray, int, bool]:
    """delete.py's rules but the eigenvalue one (kalman_loops.py's ``delete_loops``): the
    doomed tracks, how many, and whether a trace reached ``trace_bound``."""
    m = floats.shape[0]
    doomed, n_doomed, reached = np.empty(m, dtype=np.bool_), 0, False
    for t in range(m):
        # not (trace < bound), so a NaN trace reaches it too (as numpy's max carries NaN)
        reached = reached or not floats[t, d] + floats[t, d + d + 1] < trace_bound
        frames_left = max(confirm_window - ints[t, 4], 0)
        doomed[t] = ints[t, 3] >= delete_misses or (
            not confirmed[t] and _popcount(ints[t, 2]) + frames_left < confirm_hits)
        n_doomed += 1 if doomed[t] else 0
    return doomed, n_doomed, reached


_doomed = compile_loop(_doomed)[0]


def update_initiate_loops(
    floats: FloatArray, ints: IntArray, confirmed: BoolArray, rows: IntArray, cols: IntArray,
    positions: FloatArray, radii: FloatArray, P0: FloatArray, r_diagonal: bool,
    confirm_window: int, confirm_hits: int, delete_misses: int, trace_bound: float,
    first_id: int,
) -> tuple[FloatArray, IntArray, BoolArray, BoolArray, bool]:
    """update.py's ``update_tracks`` (the tracks ``rows``, ascending, updated with the
    detections ``cols``; R is ``P0``'s position block), then a new track per detection no
    track took, then delete.py's rules but the eigenvalue one on them all: the blocks,
    ``confirmed``, the doomed tracks and whether a trace reached ``trace_bound``. When
    none did, the doomed tracks are dropped here; else the caller applies the eigenvalue
    rule and drops them."""
    n, w, d = floats.shape[0], floats.shape[1], P0.shape[0]
    taken = np.zeros(positions.shape[0], dtype=np.bool_)
    for k in range(cols.size):
        taken[cols[k]] = True
    m = n + positions.shape[0] - cols.size
    out_floats, out_ints = np.empty((m, w)), np.empty((m, 5), dtype=np.int64)
    out_floats[:n] = floats
    out_confirmed = np.empty(m, dtype=np.bool_)
    hit = np.zeros(n, dtype=np.bool_)
    _update_rows(floats, rows, cols, positions, P0, r_diagonal, out_floats, hit)
    _record(floats, ints, confirmed, hit, rows.size > 0, confirm_window, confirm_hits,
            out_floats, out_ints, out_confirmed)
    for k in range(rows.size):
        t = rows[k]
        radius = floats[t, w - 1]
        out_floats[t, w - 1] = radius + (radii[cols[k]] - radius) / out_ints[t, 1]
    _new_tracks(positions, radii, taken, P0, first_id, out_floats, out_ints, n)
    out_confirmed[n:] = confirm_hits <= 1
    doomed, n_doomed, reached = _doomed(out_floats, out_ints, out_confirmed, d,
                                        confirm_window, confirm_hits, delete_misses,
                                        trace_bound)
    if reached or n_doomed == 0:
        return out_floats, out_ints, out_confirmed, doomed, reached
    kept = 0
    for t in range(m):  # the kept rows moved up, in order
        if not doomed[t]:
            out_floats[kept], out_ints[kept] = out_floats[t], out_ints[t]
            out_confirmed[kept] = out_confirmed[t]
            kept += 1
    return (out_floats[:kept].copy(), out_ints[:kept].copy(), out_confirmed[:kept].copy(),
            doomed[:0].copy(), False)


def predict_gate_loops(floats: FloatArray, F: FloatArray, Q: FloatArray, R: FloatArray,
                       z: FloatArray, gate: float
                       ) -> tuple[FloatArray, IntArray, IntArray, FloatArray, FloatArray, bool]:
    """:func:`predict_packed_loops`, then kalman_loops.py's ``gate_loops`` on the priors
    (read from their rows): the floats block and the gate's pairs, d2, det S, and whether
    the pairs are already the assignment."""
    out = _predict_packed(floats, F, Q)
    d, n_t, n_d = F.shape[0], out.shape[0], z.shape[0]
    ti = np.empty(n_t * n_d, dtype=np.int64)
    dj = np.empty(n_t * n_d, dtype=np.int64)
    d2s, dets = np.empty(n_t * n_d), np.empty(n_t * n_d)
    taken = np.zeros(n_d, dtype=np.bool_)
    m, matching = 0, True
    for i in range(n_t):
        a, b = out[i, d] + R[0, 0], out[i, d + 1] + R[0, 1]
        c = out[i, d + d + 1] + R[1, 1]
        det = a * c - b * b
        reach = gate * (a + c) * (1.0 + 1e-6)
        for j in range(n_d):
            y0 = z[j, 0] - out[i, 0]
            if y0 * y0 > reach:
                continue
            y1 = z[j, 1] - out[i, 1]
            # d2 = y^T S^-1 y, S^-1 = [[c, -b], [-b, a]] / det
            d2 = (c * (y0 * y0) - 2.0 * b * y0 * y1 + a * (y1 * y1)) / det
            if d2 <= gate:
                matching = matching and not taken[j] and (m == 0 or ti[m - 1] != i)
                taken[j] = True
                ti[m], dj[m], d2s[m], dets[m] = i, j, d2, det
                m += 1
    return out, ti[:m], dj[:m], d2s[:m], dets[:m], matching


def _members(index: IntArray, n: int) -> tuple[IntArray, IntArray]:
    """The distinct values of ``index`` (each below ``n``) ascending, and each value's
    place among them (-1 for a value not in ``index``)."""
    place = np.full(n, -1, dtype=np.int64)
    for k in range(index.size):
        place[index[k]] = 0
    members, count = np.empty(n, dtype=np.int64), 0
    for i in range(n):
        if place[i] == 0:
            place[i], members[count] = count, i
            count += 1
    return members[:count], place


_members = compile_loop(_members)[0]


def gated_problem_loops(ti: IntArray, dj: IntArray, cost: FloatArray, n_tracks: int,
                        n_detections: int, not_gated: float
                        ) -> tuple[int, IntArray, IntArray, FloatArray]:
    """association.py's ``_solve`` up to its solver, for the gated pairs (``ti``, ``dj``)
    of one problem: the pair to take when the problem is one row (or column) whose least
    cost is unique (else -1), its tracks and detections ascending, and its cost matrix,
    ``not_gated`` where no pair is."""
    tracks, row_of = _members(ti, n_tracks)
    detections, col_of = _members(dj, n_detections)
    if tracks.size == 1 or detections.size == 1:
        # Python's min (the first of equal ones) and count; a NaN is only itself
        best = cost[0]
        for k in range(1, cost.size):
            if cost[k] < best:
                best = cost[k]
        first, count = (0, 1) if best != best else (-1, 0)
        for k in range(cost.size):
            if cost[k] == best:
                count += 1
                first = k if first < 0 else first
        if count == 1:
            return first, tracks, detections, np.empty((0, 0))
    matrix = np.full((tracks.size, detections.size), not_gated)
    for k in range(ti.size):
        matrix[row_of[ti[k]], col_of[dj[k]]] = cost[k]
    return -1, tracks, detections, matrix
