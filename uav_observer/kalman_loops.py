"""The tracker's per-track arithmetic as plain loops over float64 arrays, in the subset
numba compiles (uav_observer/kalman_kernel.py compiles them and chooses between them and
the array forms of predict.py, association.py, update.py and delete.py).

A frame's numpy calls cost about a microsecond each whatever their size, and the array
forms make a hundred and more of them; a loop is one call. Each loop spells out the
order in which numpy (through OpenBLAS) computes the array form it stands for, so the
two give the same numbers to the bit: every element of a matrix product ``A @ B`` is a
chain of fused multiply-adds over k in ascending order, started from +0 (OpenBLAS's
dgemm micro-kernel), the product of a (d, 2) matrix and a 2-vector is the same chain in
descending order (its dgemv kernel), and everything else is + - * / rounded alike
compiled or not. The one product numpy routes differently, a single state row times
F^T (a vector-matrix product), stays with numpy (predict.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from protocol.compiled import compile_loop, fma

__all__ = ["delete_loops", "gate_loops", "predict_loops", "update_loops"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def _popcount(bits: int) -> int:
    """Set bits of a non-negative int64 (``np.bitwise_count``)."""
    count = 0
    while bits:
        bits &= bits - 1
        count += 1
    return count


_popcount = compile_loop(_popcount)[0]


def predict_loops(x: FloatArray, P: FloatArray, F: FloatArray, Q: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """``x @ F.T`` and ``F @ P @ F.T + Q`` for every track: x (n, d), P (n, d, d)."""
    n, d = x.shape
    x_out = np.empty((n, d))
    P_out = np.empty((n, d, d))
    FP = np.empty((d, d))
    for t in range(n):
        for i in range(d):
            acc = 0.0
            for k in range(d):
                acc = fma(x[t, k], F[i, k], acc)
            x_out[t, i] = acc
        for i in range(d):
            for j in range(d):
                acc = 0.0
                for k in range(d):
                    acc = fma(F[i, k], P[t, k, j], acc)
                FP[i, j] = acc
        for i in range(d):
            for j in range(d):
                acc = 0.0
                for k in range(d):
                    acc = fma(FP[i, k], F[j, k], acc)
                P_out[t, i, j] = acc + Q[i, j]
    return x_out, P_out


def gate_loops(x: FloatArray, P: FloatArray, R: FloatArray, z: FloatArray, gate: float
               ) -> tuple[IntArray, IntArray, FloatArray, FloatArray, bool]:
    """Every pair (track i, detection j) with ``d2 <= gate``, by track then detection:
    their indices, d2 and det S_i (association.py's ``gate_pairs``, every pair at once),
    and whether no track and no detection is in two of them (then they are the
    assignment: association.py's ``_is_sorted_matching``).

    A pair whose x offset alone is clearly beyond the gate (y0² > gate trace S, which d2
    <= gate rules out as lambda_max <= trace) is passed over before its d2."""
    n_t, n_d = x.shape[0], z.shape[0]
    ti = np.empty(n_t * n_d, dtype=np.int64)
    dj = np.empty(n_t * n_d, dtype=np.int64)
    d2s = np.empty(n_t * n_d)
    dets = np.empty(n_t * n_d)
    taken = np.zeros(n_d, dtype=np.bool_)
    m, matching = 0, True
    for i in range(n_t):
        a, b, c = P[i, 0, 0] + R[0, 0], P[i, 0, 1] + R[0, 1], P[i, 1, 1] + R[1, 1]
        det = a * c - b * b
        reach = gate * (a + c) * (1.0 + 1e-6)
        for j in range(n_d):
            y0 = z[j, 0] - x[i, 0]
            if y0 * y0 > reach:
                continue
            y1 = z[j, 1] - x[i, 1]
            # d2 = y^T S^-1 y, S^-1 = [[c, -b], [-b, a]] / det
            d2 = (c * (y0 * y0) - 2.0 * b * y0 * y1 + a * (y1 * y1)) / det
            if d2 <= gate:
                # a second pair of this track, or of this detection
                matching = matching and not taken[j] and (m == 0 or ti[m - 1] != i)
                taken[j] = True
                ti[m], dj[m], d2s[m], dets[m] = i, j, d2, det
                m += 1
    return ti[:m], dj[:m], d2s[:m], dets[:m], matching


def _joseph(x: FloatArray, P: FloatArray, z: FloatArray, R: FloatArray, r_diagonal: bool,
            x_out: FloatArray, P_out: FloatArray, scratch: FloatArray) -> None:
    """One track's Kalman update, Joseph form, H = [I 0] (update.py's ``kalman_update``),
    into ``x_out`` and ``P_out``; ``scratch`` (3, d, d) is room for K, KR, I - K H and
    (I - K H) P."""
    d = x.shape[0]
    K, KR, I_KH, A = scratch[0, :, :2], scratch[0, :, 2:4], scratch[1], scratch[2]
    # S = H P H^T + R and its inverse [[s11, -s01], [-s10, s00]] / det
    s00, s01, s10, s11 = P[0, 0] + R[0, 0], P[0, 1] + R[0, 1], P[1, 0] + R[1, 0], \
        P[1, 1] + R[1, 1]
    det = s00 * s11 - s01 * s10
    i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    # K = P H^T S^-1
    for i in range(d):
        K[i, 0] = fma(P[i, 1], i10, fma(P[i, 0], i00, 0.0))
        K[i, 1] = fma(P[i, 1], i11, fma(P[i, 0], i01, 0.0))
    # x = x + K y, y = z - H x
    y0, y1 = z[0] - x[0], z[1] - x[1]
    for i in range(d):
        x_out[i] = x[i] + fma(K[i, 0], y0, fma(K[i, 1], y1, 0.0))
    # I - K H, K H being K's two columns followed by zeros (each a chain on +0)
    for i in range(d):
        for j in range(d):
            kh = fma(K[i, 1], 1.0 if j == 1 else 0.0, fma(K[i, 0], 1.0 if j == 0 else 0.0, 0.0))
            I_KH[i, j] = (1.0 if i == j else 0.0) - kh
    for i in range(d):
        for j in range(d):
            acc = 0.0
            for k in range(d):
                acc = fma(I_KH[i, k], P[k, j], acc)
            A[i, j] = acc
    # K R, a scaling of K's columns when R is diagonal
    for i in range(d):
        for j in range(2):
            KR[i, j] = K[i, j] * R[j, j] if r_diagonal else fma(
                K[i, 1], R[1, j], fma(K[i, 0], R[0, j], 0.0))
    # P = (I - K H) P (I - K H)^T + K R K^T
    for i in range(d):
        for j in range(d):
            acc = 0.0
            for k in range(d):
                acc = fma(A[i, k], I_KH[j, k], acc)
            P_out[i, j] = acc + fma(KR[i, 1], K[j, 1], fma(KR[i, 0], K[j, 0], 0.0))


# called from the compiled loop, so compiled before its first call
_joseph = compile_loop(_joseph)[0]


def update_loops(x: FloatArray, P: FloatArray, z: FloatArray, radius: FloatArray,
                 hits_in: IntArray, history_in: IntArray, misses_in: IntArray, age_in: IntArray,
                 confirmed: BoolArray, rows: IntArray, z_hit: FloatArray, r_hit: FloatArray,
                 R: FloatArray, r_diagonal: bool, window_mask: int, confirm_hits: int
                 ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, IntArray, IntArray,
                            IntArray, IntArray, BoolArray]:
    """update.py's ``update_tracks``: the tracks ``rows`` (ascending) updated with the
    positions ``z_hit`` and radii ``r_hit``, every track's hit or miss recorded."""
    n, d = x.shape
    x_out, P_out, z_out = x.copy(), P.copy(), z.copy()
    radius_out, confirmed_out = radius.copy(), np.empty(n, dtype=np.bool_)
    hits_out, history_out = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    misses_out, age_out = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    hit = np.zeros(n, dtype=np.bool_)
    scratch = np.empty((3, d, max(d, 4)))
    for k in range(rows.size):
        t = rows[k]
        hit[t] = True
        z_out[t, 0], z_out[t, 1] = z_hit[k, 0], z_hit[k, 1]
        _joseph(x[t], P[t], z_out[t], R, r_diagonal, x_out[t], P_out[t], scratch)
    for t in range(n):
        hits = hits_in[t] + (1 if hit[t] else 0)
        if rows.size:
            # running mean of the measured radius (a track without a detection adds 0)
            radius_out[t] = radius[t] + (radius[t] - radius[t]) / hits
        history = ((history_in[t] << 1) | (1 if hit[t] else 0)) & window_mask
        hits_out[t], history_out[t] = hits, history
        misses_out[t] = 0 if hit[t] else misses_in[t] + 1
        age_out[t] = age_in[t] + 1
        confirmed_out[t] = confirmed[t] or _popcount(history) >= confirm_hits
    for k in range(rows.size):
        t = rows[k]
        radius_out[t] = radius[t] + (r_hit[k] - radius[t]) / hits_out[t]
    return (x_out, P_out, z_out, radius_out, hits_out, history_out, misses_out, age_out,
            confirmed_out)


def delete_loops(P: FloatArray, misses: IntArray, age: IntArray, history: IntArray,
                 confirmed: BoolArray, delete_misses: int, confirm_window: int,
                 confirm_hits: int, trace_bound: float) -> tuple[BoolArray, bool]:
    """delete.py's rules but the eigenvalue one: the doomed tracks, and whether any
    track's trace reaches ``trace_bound`` (then delete.py checks the eigenvalues)."""
    n = misses.size
    doomed = np.empty(n, dtype=np.bool_)
    reached = False
    for t in range(n):
        # not (trace < bound), so a NaN trace reaches it too (as numpy's max carries NaN)
        reached = reached or not P[t, 0, 0] + P[t, 1, 1] < trace_bound
        frames_left = max(confirm_window - age[t], 0)
        doomed[t] = misses[t] >= delete_misses or (
            not confirmed[t] and _popcount(history[t]) + frames_left < confirm_hits)
    return doomed, reached
