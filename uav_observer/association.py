"""Stage 2, gate and associate: which detection updates which track.

Gate: a detection z may update track i when its squared Mahalanobis distance
``d2 = (z - H x_i)^T S_i^-1 (z - H x_i)``, with ``S_i = H P_i H^T + R``, is at most the
chi-square quantile of 2 degrees of freedom at ``tracker.gate_probability``.

Associate: global nearest neighbour. Among the gated pairs, the assignment with the most
pairs and, among those, the least total cost ``d2 + ln det S_i`` (the negative
log-likelihood up to a constant, so a wide tentative track does not win a detection from a
tight confirmed one just because its d2 is smaller), solved with
``scipy.optimize.linear_sum_assignment``. Large problems are cut into the connected
components of the gate graph (pairs found with a k-d tree) and solved one by one, which
gives the same assignment.
"""

from __future__ import annotations

import math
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
from uav_observer.sensor import Detections
from uav_observer.tracks import TrackSet

__all__ = [
    "Association",
    "Associator",
    "GatedPairs",
    "GlobalNearestNeighbour",
    "assign_gated",
    "gate_pairs",
    "nearby_pairs",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DENSE_LIMIT = 4096
"""Up to this many track-detection pairs, gate all pairs and solve one dense problem."""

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
    tracks: TrackSet, detections: Detections, model: MotionModel, gate: float
) -> GatedPairs:
    """The pairs with ``d2 <= gate`` (see the module docstring)."""
    n_t, n_d = len(tracks), len(detections)
    if n_t == 0 or n_d == 0:
        return _empty_pairs()
    predicted = tracks.x @ model.H.T
    # S = H P H^T + R, a 2x2 per track: [[a, b], [b, c]]
    S = model.H @ tracks.P @ model.H.T + model.R
    a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    det = a * c - b * b
    if n_t * n_d <= DENSE_LIMIT:
        ti, dj = (index.ravel() for index in np.indices((n_t, n_d), dtype=np.int64))
    else:
        # d2 <= gate implies |y|^2 <= gate * lambda_max(S): a Euclidean pre-gate
        lambda_max = (a + c) / 2.0 + np.hypot((a - c) / 2.0, b)
        radius = math.sqrt(gate * float(lambda_max.max()))
        ti, dj = nearby_pairs(predicted, detections.positions, radius)
    y = detections.positions[dj] - predicted[ti]
    # d2 = y^T S^-1 y, S^-1 = [[c, -b], [-b, a]] / det
    d2 = (c[ti] * y[:, 0] ** 2 - 2.0 * b[ti] * y[:, 0] * y[:, 1]
          + a[ti] * y[:, 1] ** 2) / det[ti]
    keep = d2 <= gate
    ti, dj, d2 = ti[keep], dj[keep], d2[keep]
    return GatedPairs(ti, dj, d2, d2 + np.log(det[ti]))


def _solve_dense(
    ti: IntArray, dj: IntArray, cost: FloatArray
) -> tuple[IntArray, IntArray]:
    """Optimal assignment of the gated pairs of one problem, in local dense indices."""
    rows_u, rows = np.unique(ti, return_inverse=True)
    cols_u, cols = np.unique(dj, return_inverse=True)
    matrix = np.full((rows_u.size, cols_u.size), _NOT_GATED)
    matrix[rows, cols] = cost
    r, c = linear_sum_assignment(matrix)
    ok = matrix[r, c] < _NOT_GATED
    return rows_u[r[ok]], cols_u[c[ok]]


def _local_index(component: IntArray, member: IntArray) -> tuple[IntArray, IntArray]:
    """Index of each pair's ``member`` among its component's members, and member counts."""
    # unique (component, member) keys come out sorted by component, then member
    key = component * (int(member.max()) + 1) + member
    unique_keys, inverse = np.unique(key, return_inverse=True)
    owner = unique_keys // (int(member.max()) + 1)
    first = np.searchsorted(owner, owner, side="left")
    return (inverse - first[inverse]).astype(np.int64), np.bincount(owner)


def _solve_by_component(
    pairs: GatedPairs, n_tracks: int
) -> tuple[IntArray, IntArray]:
    """Split the gate graph into connected components and solve each."""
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


def assign_gated(pairs: GatedPairs, n_tracks: int, n_detections: int) -> Association:
    """Global nearest neighbour assignment of the gated ``pairs``."""
    if pairs.track_index.size == 0:
        empty = np.empty(0, dtype=np.int64)
        return Association(empty, empty, n_tracks, n_detections)
    if n_tracks * n_detections <= DENSE_LIMIT:
        rows, cols = _solve_dense(pairs.track_index, pairs.detection_index, pairs.cost)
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
