"""Stage 2, gate and associate: which detection updates which track.

Gate: a detection z may update track i when its squared Mahalanobis distance
``d2 = (z - H x_i)^T S_i^-1 (z - H x_i)``, with ``S_i = H P_i H^T + R``, is at most the
chi-square quantile of 2 degrees of freedom at ``tracker.gate_probability``.

Associate: global nearest neighbour. Among the gated pairs, the assignment with the most
pairs and, among those, the least total cost ``d2 + ln det S_i`` (the negative
log-likelihood up to a constant, so a wide tentative track does not win a detection from a
tight confirmed one just because its d2 is smaller), solved with
``scipy.optimize.linear_sum_assignment``. Large problems are cut into the connected
components of the gate graph and solved one by one, which gives the same assignment; when
no track and no detection is in two gated pairs (most frames), the pairs are the
assignment and no solver runs. Large problems gate only the pairs within a band of each
track on both axes, which the gate implies, instead of trying every pair.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from scipy.stats import chi2

from uav_observer.kalman import MotionModel
from uav_observer.kalman_kernel import compiled, gate_kernel, problem_kernel
from uav_observer.sensor import Detections
from uav_observer.tracks import TrackSet

__all__ = [
    "Association",
    "Associator",
    "GatedPairs",
    "GlobalNearestNeighbour",
    "assign_gated",
    "gate_pairs",
    "band_pairs",
    "nearby_pairs",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DENSE_LIMIT = 4096
"""Up to this many track-detection pairs, solve one dense problem; above, one per component."""

LOOP_LIMIT = 100_000
"""Up to this many pairs, gate in the compiled loop (every pair); above, the band pre-gate
in array form is faster. Both keep the same pairs with the same d2."""

_BAND_SLACK = 1e-6
"""Relative margin on the pre-gate's band half-width, far above the rounding of d2."""

_NOT_GATED = 1e9
"""Cost of a pair outside the gate in a dense problem: larger than any sum of real costs."""


@dataclass(frozen=True, slots=True, eq=False)
class Association:
    """Pairs (``track_index[k]``, ``detection_index[k]``), sorted by track index."""

    track_index: IntArray
    detection_index: IntArray
    n_tracks: int
    n_detections: int

    def unassigned_tracks(self) -> IntArray:
        """Indices of the tracks that got no detection."""
        mask = np.ones(self.n_tracks, dtype=np.bool_)
        mask[self.track_index] = False
        return np.flatnonzero(mask)

    def unassigned_detections(self) -> IntArray:
        """Indices of the detections that updated no track."""
        if self.detection_index.size == self.n_detections:
            return np.empty(0, dtype=np.int64)
        mask = np.ones(self.n_detections, dtype=np.bool_)
        mask[self.detection_index] = False
        return np.flatnonzero(mask)


class Associator(Protocol):
    """What the tracker calls for stage 2."""

    def __call__(
        self, tracks: TrackSet, detections: Detections, model: MotionModel
    ) -> Association: ...


@dataclass(frozen=True, slots=True, eq=False)
class GatedPairs:
    """Track-detection pairs inside the gate, with squared distance ``d2`` and ``cost``."""

    track_index: IntArray
    detection_index: IntArray
    d2: FloatArray
    cost: FloatArray
    matching: bool | None = None
    """Whether no track and no detection is in two pairs, when the gate knew it."""


def _empty_pairs() -> GatedPairs:
    ints = np.empty(0, dtype=np.int64)
    return GatedPairs(ints, ints, np.empty(0), np.empty(0))


def nearby_pairs(a: FloatArray, b: FloatArray, radius: float) -> tuple[IntArray, IntArray]:
    """All (i, j) with |a_i - b_j| <= radius, from two k-d trees."""
    found = cKDTree(a).sparse_distance_matrix(
        cKDTree(b), max_distance=radius * (1.0 + 1e-9) + 1e-12, output_type="ndarray"
    )
    return found["i"].astype(np.int64), found["j"].astype(np.int64)


def gate_pairs(
    tracks: TrackSet, detections: Detections, model: MotionModel, gate: float,
    loops: bool = True,
) -> GatedPairs:
    """The pairs with ``d2 <= gate`` (see the module docstring), sorted by track index,
    then detection index; through the compiled loop unless ``loops`` is False."""
    n_t, n_d = len(tracks), len(detections)
    if n_t == 0 or n_d == 0:
        return _empty_pairs()
    if loops and model.measures_position and n_t * n_d <= LOOP_LIMIT and compiled():
        # every pair at once, each clearly out of reach passed over before its d2
        ti, dj, d2, det, matching = gate_kernel(tracks.x, tracks.P, model.R,
                                                detections.positions, gate)
        return GatedPairs(ti, dj, d2, d2 + np.log(det), matching)
    if model.measures_position:
        # H x and S = H P H^T + R, a 2x2 per track: [[a, b], [b, c]]
        predicted, S = tracks.x[:, :2], tracks.P[:, :2, :2] + model.R
    else:
        predicted, S = tracks.x @ model.H.T, model.H @ tracks.P @ model.H.T + model.R
    z = detections.positions
    if n_t * n_d <= DENSE_LIMIT:
        # every pair at once, (n_t, n_d) arrays; per-track values as (n_t, 1) columns
        a, b, c = S[:, 0, :1], S[:, 0, 1:], S[:, 1, 1:]
        det = a * c - b * b
        # y = z_j - H x_i
        y0 = z[:, 0] - predicted[:, :1]
        y1 = z[:, 1] - predicted[:, 1:]
        # d2 = y^T S^-1 y, S^-1 = [[c, -b], [-b, a]] / det
        d2 = (c * y0**2 - 2.0 * b * y0 * y1 + a * y1**2) / det
        inside = d2 <= gate
        ti, dj = np.nonzero(inside)
        d2 = d2[inside]
        return GatedPairs(ti, dj, d2, d2 + np.log(det[ti, 0]))
    a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    det = a * c - b * b
    # d2 <= gate implies |y|^2 <= gate * lambda_max(S): a pre-gate on each axis
    lambda_max = (a + c) / 2.0 + np.hypot((a - c) / 2.0, b)
    half_width = np.sqrt(gate * lambda_max) * (1.0 + _BAND_SLACK)
    ti, dj = band_pairs(predicted, z, half_width)
    y = z[dj] - predicted[ti]
    d2 = (c[ti] * y[:, 0] ** 2 - 2.0 * b[ti] * y[:, 0] * y[:, 1]
          + a[ti] * y[:, 1] ** 2) / det[ti]
    keep = d2 <= gate
    # by track, then detection, as every pair at once gives them
    order = np.flatnonzero(keep)[np.lexsort((dj[keep], ti[keep]))]
    ti, dj, d2 = ti[order], dj[order], d2[order]
    return GatedPairs(ti, dj, d2, d2 + np.log(det[ti]))


def band_pairs(a: FloatArray, b: FloatArray, half_width: FloatArray
               ) -> tuple[IntArray, IntArray]:
    """All (i, j) with |a_i - b_j| <= half_width_i on both axes, i ascending: the points
    b sorted by x, each a_i's x-band found by bisection, then cut to its y-band."""
    by_x = np.argsort(b[:, 0], kind="stable")
    xs = b[by_x, 0]
    lo = np.searchsorted(xs, a[:, 0] - half_width, side="left")
    count = np.searchsorted(xs, a[:, 0] + half_width, side="right") - lo
    ti = np.repeat(np.arange(len(a), dtype=np.int64), count)
    # the k-th pair of track i is band member lo_i + k: pair index less the run's start
    first = np.cumsum(count) - count
    dj = by_x[np.arange(ti.size) + np.repeat(lo - first, count)]
    near = np.abs(b[dj, 1] - a[ti, 1]) <= half_width[ti]
    return ti[near], dj[near]


def _is_sorted_matching(ti: IntArray, dj: IntArray) -> bool:
    """Whether the track indices rise strictly (each track in one pair, in order) and no
    detection is in two pairs: then the pairs are the assignment (the only one with the
    most pairs) and no solver is needed."""
    if ti.size <= 64:  # small: Python beats numpy's per-call cost
        tl = ti.tolist()
        return (all(a < b for a, b in zip(tl, tl[1:], strict=False))
                and len(set(dj.tolist())) == dj.size)
    return bool((ti[1:] > ti[:-1]).all() and np.bincount(dj).max() <= 1)


def _solve_dense(
    ti: IntArray, dj: IntArray, cost: FloatArray, n_tracks: int, n_detections: int
) -> tuple[IntArray, IntArray]:
    """Optimal assignment of the gated pairs of one problem, in global indices: the
    problem built by the compiled loop where it runs (the same matrix), else :func:`_solve`."""
    if compiled():
        k, tracks, detections, matrix = problem_kernel(ti, dj, cost, n_tracks, n_detections,
                                                       _NOT_GATED)
        if k >= 0:
            return ti[k:k + 1], dj[k:k + 1]
        r, c = linear_sum_assignment(matrix)
        ok = matrix[r, c] < _NOT_GATED
        return tracks[r[ok]], detections[c[ok]]
    rows, cols = _solve(ti.tolist(), dj.tolist(), cost.tolist())
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64)


def _solve(ti: list[int], dj: list[int], cost: list[float]) -> tuple[list[int], list[int]]:
    """One problem: a matrix over its tracks and detections (each in index order), not
    gated pairs at :data:`_NOT_GATED`, the optimal assignment less those pairs."""
    tracks, detections = sorted(set(ti)), sorted(set(dj))
    if len(tracks) == 1 or len(detections) == 1:
        # one row (or column): the solver takes its least cost, unless two are equal
        best = min(cost)
        if cost.count(best) == 1:
            k = cost.index(best)
            return [ti[k]], [dj[k]]
    row_of = {t: r for r, t in enumerate(tracks)}
    col_of = {d: c for c, d in enumerate(detections)}
    matrix = np.full((len(tracks), len(detections)), _NOT_GATED)
    matrix[[row_of[t] for t in ti], [col_of[d] for d in dj]] = cost
    r, c = linear_sum_assignment(matrix)
    ok = (matrix[r, c] < _NOT_GATED).tolist()
    return ([tracks[k] for k, keep in zip(r.tolist(), ok, strict=True) if keep],
            [detections[k] for k, keep in zip(c.tolist(), ok, strict=True) if keep])


_UNION_FIND_LIMIT = 256
"""Up to this many pairs in shared components, find and solve them in Python; above, find
them with scipy and index them with numpy (fewer calls per component)."""


def _components(ti: IntArray, dj: IntArray, n_tracks: int) -> list[list[int]]:
    """The pairs (positions in ``ti``, ``dj``) of each connected component of the gate
    graph, each in pair order."""
    labels = _union_find(ti.tolist(), [n_tracks + j for j in dj.tolist()])
    members: dict[int, list[int]] = {}
    for k, label in enumerate(labels):
        members.setdefault(label, []).append(k)
    return list(members.values())


def _union_find(a: list[int], b: list[int]) -> list[int]:
    """A component label per edge (a[k], b[k]) of a graph on integer nodes."""
    parent: dict[int, int] = {}

    def root(node: int) -> int:
        while (up := parent.setdefault(node, node)) != node:
            parent[node] = node = parent.setdefault(up, up)
        return node

    for i, j in zip(a, b, strict=True):
        ri, rj = root(i), root(j)
        if ri != rj:
            parent[ri] = rj
    return [root(i) for i in a]


def _local_index(component: IntArray, member: IntArray) -> tuple[IntArray, IntArray]:
    """Index of each pair's ``member`` among its component's members, and member counts."""
    # unique (component, member) keys come out sorted by component, then member
    key = component * (int(member.max()) + 1) + member
    unique_keys, inverse = np.unique(key, return_inverse=True)
    owner = unique_keys // (int(member.max()) + 1)
    first = np.searchsorted(owner, owner, side="left")
    return (inverse - first[inverse]).astype(np.int64), np.bincount(owner)


def _solve_many_components(
    pairs: GatedPairs, n_tracks: int
) -> tuple[IntArray, IntArray]:
    """:func:`_solve_by_component` for many shared pairs: the components' local indices
    found for all of them at once, then one solve each."""
    ti, dj = pairs.track_index, pairs.detection_index
    n = n_tracks + int(dj.max()) + 1
    graph = coo_matrix((np.ones(ti.size), (ti, n_tracks + dj)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    component = labels[ti].astype(np.int64)
    lonely = np.bincount(component)[component] == 1
    # a component with one pair is one track and one detection: assign it directly
    rows, cols = [ti[lonely]], [dj[lonely]]
    order = np.flatnonzero(~lonely)
    order = order[np.argsort(component[order], kind="stable")]
    if order.size == 0:
        return ti[lonely], dj[lonely]
    comp, tt, dd, cost = component[order], ti[order], dj[order], pairs.cost[order]
    local_row, n_rows = _local_index(comp, tt)
    local_col, n_cols = _local_index(comp, dd)
    starts = np.flatnonzero(np.r_[True, np.diff(comp) != 0])
    ends = np.r_[starts[1:], comp.size]
    for start, end in zip(starts.tolist(), ends.tolist(), strict=True):
        c_id = comp[start]
        matrix = np.full((n_rows[c_id], n_cols[c_id]), _NOT_GATED)
        r_loc, c_loc = local_row[start:end], local_col[start:end]
        matrix[r_loc, c_loc] = cost[start:end]
        r, c = linear_sum_assignment(matrix)
        ok = matrix[r, c] < _NOT_GATED
        # back to global indices through any pair of this component with that local index
        track_of = np.empty(n_rows[c_id], dtype=np.int64)
        track_of[r_loc] = tt[start:end]
        detection_of = np.empty(n_cols[c_id], dtype=np.int64)
        detection_of[c_loc] = dd[start:end]
        rows.append(track_of[r[ok]])
        cols.append(detection_of[c[ok]])
    return np.concatenate(rows), np.concatenate(cols)


def _solve_by_component(
    pairs: GatedPairs, n_tracks: int
) -> tuple[IntArray, IntArray]:
    """Split the gate graph into connected components and solve each."""
    ti, dj = pairs.track_index, pairs.detection_index
    # a component with one pair is one track and one detection: assign it directly
    lonely = (np.bincount(ti, minlength=n_tracks)[ti] == 1) & (np.bincount(dj)[dj] == 1)
    shared = np.flatnonzero(~lonely)
    if shared.size == 0:
        return ti, dj
    if shared.size > _UNION_FIND_LIMIT:
        return _solve_many_components(pairs, n_tracks)
    rows, cols = ti[lonely].tolist(), dj[lonely].tolist()
    tt, dd, cost = ti[shared].tolist(), dj[shared].tolist(), pairs.cost[shared].tolist()
    for members in _components(ti[shared], dj[shared], n_tracks):
        r, c = _solve([tt[k] for k in members], [dd[k] for k in members],
                      [cost[k] for k in members])
        rows += r
        cols += c
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64)


def assign_gated(pairs: GatedPairs, n_tracks: int, n_detections: int) -> Association:
    """Global nearest neighbour assignment of the gated ``pairs``."""
    if pairs.track_index.size == 0:
        empty = np.empty(0, dtype=np.int64)
        return Association(empty, empty, n_tracks, n_detections)
    matching = pairs.matching
    if matching is None:
        matching = _is_sorted_matching(pairs.track_index, pairs.detection_index)
    if matching:
        return Association(pairs.track_index, pairs.detection_index, n_tracks, n_detections)
    if n_tracks * n_detections <= DENSE_LIMIT:
        rows, cols = _solve_dense(pairs.track_index, pairs.detection_index, pairs.cost,
                                  n_tracks, n_detections)
    else:
        rows, cols = _solve_by_component(pairs, n_tracks)
    order = np.argsort(rows, kind="stable")
    return Association(rows[order].astype(np.int64), cols[order].astype(np.int64),
                       n_tracks, n_detections)


@dataclass(frozen=True, slots=True)
class GlobalNearestNeighbour:
    """Chi-square gate plus global nearest neighbour (the default :class:`Associator`)."""

    gate: float
    """Threshold on d2 (chi-square with 2 degrees of freedom)."""

    @classmethod
    def from_probability(cls, gate_probability: float) -> GlobalNearestNeighbour:
        """The gate that keeps a true detection with probability ``gate_probability``."""
        return cls(float(chi2.ppf(gate_probability, df=2)))

    def __call__(
        self, tracks: TrackSet, detections: Detections, model: MotionModel
    ) -> Association:
        pairs = gate_pairs(tracks, detections, model, self.gate)
        return assign_gated(pairs, len(tracks), len(detections))
