"""Tracking metrics: truth obstacles against published tracks, frame by frame.

Only confirmed tracks count (a tentative track published with ``publish_tentative`` is
ignored). Per frame:

- **assignment**: tracks to truth obstacles (all of them, so a track coasting on an
  obstacle that just left the footprint is not false) by ``linear_sum_assignment`` on the
  centre distance; pairs farther apart than ``cutoff`` (m) are not assigned. Both this
  and GOSPA split into the connected groups of points closer than the cutoff (a KD-tree
  finds them) once a frame has more than ``DENSE_PAIRS`` pairs: no pair across groups can
  improve either assignment, so the result is the same, and the cost grows with the
  groups' sizes instead of n³ (1,000 obstacles in view: ~150 ms -> a few ms per frame).
- **RMSE**: over every assigned pair of every frame, ``sqrt(mean |p_track - p_truth|^2)``
  for position (m) and velocity (m/s).
- **GOSPA** (Rahmathullah, Garcia-Fernandez, Svensson 2017) with c = 2 m, p = 2,
  alpha = 2, between the tracks and the truth the observer is accountable for: the
  visible obstacles plus any obstacle a track is assigned to.
- **id switches**: a truth obstacle whose assigned track id differs from the id it was last
  assigned (a gap without a track in between does not reset it).
- **false-track rate**: unassigned confirmed tracks per frame.
- **missed-target rate**: visible obstacles (``visible_ids``) without a track, per frame.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from protocol.messages import ObstacleTruth, Track, TrackStatus
from uav_observer.association import nearby_pairs
from uav_observer.footprint import Disc, Footprint
from uav_observer.metrics_loops import disc_contains, frame_costs, pair_errors
from uav_observer.truth_table import truth_table

__all__ = ["FrameAssignment", "TrackingMetrics", "assign_tracks", "gospa"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


DENSE_PAIRS = 2500
"""Up to this many (truth, estimate) pairs a frame is solved as one dense assignment."""


Groups = list[tuple[IntArray, IntArray]]


def _groups(a: FloatArray, b: FloatArray, radius: float
            ) -> tuple[IntArray, IntArray, IntArray, Groups, IntArray]:
    """Connected groups of the graph of pairs <= radius, each with at least one point on
    both sides (lone points pair with nothing), in the order of their labels: the
    one-to-one groups as index arrays into a and b (their only possible pair) with their
    labels, and every larger group as (indices into a, into b) with their labels."""
    rows, cols = nearby_pairs(a, b, radius)
    n, m = len(a), len(b)
    empty = np.empty(0, dtype=np.int64)
    if not len(rows):
        return empty, empty, empty, [], empty
    graph = coo_matrix((np.ones(len(rows)), (rows, cols + n)), shape=(n + m, n + m))
    count, label = connected_components(graph, directed=False)
    on_a = np.bincount(label[:n], minlength=count)
    on_b = np.bincount(label[n:], minlength=count)
    single = (on_a == 1) & (on_b == 1)
    # each one-to-one group holds exactly one nearby pair: that pair is its assignment
    lone = single[label[rows]]
    order = np.argsort(label[rows[lone]], kind="stable")
    single_a, single_b = rows[lone][order], cols[lone][order]
    larger = np.flatnonzero((on_a > 0) & (on_b > 0) & ~single)
    out: Groups = []
    if len(larger):
        # members of every larger group at once (sorted by label), not an O(n) scan each
        keep = np.isin(label, larger)
        members = np.flatnonzero(keep)
        members = members[np.argsort(label[members], kind="stable")]
        starts = np.flatnonzero(np.diff(label[members])) + 1
        for group in np.split(members, starts):
            out.append((group[group < n], group[group >= n] - n))
    return (single_a.astype(np.int64), single_b.astype(np.int64),
            label[single_a].astype(np.int64), out, larger.astype(np.int64))


def _assignment(cost_of: Callable[[FloatArray], FloatArray], a: FloatArray, b: FloatArray,
                radius: float) -> tuple[IntArray, IntArray]:
    """Optimal assignment of the cost ``cost_of(distances)``, solved per group of points
    closer than ``radius`` when the frame is large (the module docstring says why)."""
    if len(a) * len(b) <= DENSE_PAIRS:
        rows, cols = linear_sum_assignment(cost_of(_distances(a, b)))
        return rows.astype(np.int64), cols.astype(np.int64)
    single_a, single_b, single_label, groups, group_label = _groups(a, b, radius)
    found_rows, found_cols, labels = [single_a], [single_b], [single_label]
    for (ia, ib), label in zip(groups, group_label.tolist(), strict=True):
        rows, cols = linear_sum_assignment(cost_of(_distances(a[ia], b[ib])))
        found_rows.append(ia[rows])
        found_cols.append(ib[cols])
        labels.append(np.full(len(rows), label, dtype=np.int64))
    # in group order, as one solve per group in label order gives them
    order = np.argsort(np.concatenate(labels), kind="stable")
    return np.concatenate(found_rows)[order], np.concatenate(found_cols)[order]


def _distances(a: FloatArray, b: FloatArray) -> FloatArray:
    """Centre distances, shape (len(a), len(b)): ``sqrt(dx^2 + dy^2)``, the operations
    ``np.linalg.norm`` makes over the last axis of the differences, without its checks."""
    dx = a[:, 0, None] - b[None, :, 0]
    dy = a[:, 1, None] - b[None, :, 1]
    out: FloatArray = np.sqrt(dx * dx + dy * dy)
    return out


def gospa(
    truth: FloatArray, estimates: FloatArray, c: float = 2.0, p: float = 2.0
) -> float:
    """GOSPA distance (alpha = 2) between point sets ``truth`` (n, 2) and ``estimates`` (m, 2).

    ``d = (min_gamma sum_(i,j in gamma) d_ij^p + c^p / 2 (n + m - 2 |gamma|))^(1/p)``
    over assignments gamma of pairs closer than c. With distances capped at c this equals
    an optimal assignment of ``min(d, c)^p`` plus ``c^p / 2`` per unmatched point of the
    larger set.
    """
    truth = np.asarray(truth, dtype=np.float64).reshape(-1, 2)
    estimates = np.asarray(estimates, dtype=np.float64).reshape(-1, 2)
    n, m = len(truth), len(estimates)
    total = c**p / 2.0 * abs(n - m)
    if n and m:
        rows, cols = _assignment(lambda d: np.minimum(d, c) ** p, truth, estimates, c)
        paired = np.minimum(np.linalg.norm(truth[rows] - estimates[cols], axis=1), c) ** p
        # every point of the smaller set left out of a group's pairs costs c^p (two halves)
        unpaired = min(n, m) - len(rows)
        total += float(paired.sum()) + c**p * unpaired
    return float(total ** (1.0 / p))


@dataclass(frozen=True, slots=True, eq=False)
class FrameAssignment:
    """Pairs (``truth_index[k]``, ``track_index[k]``) of one frame."""

    truth_index: IntArray
    track_index: IntArray


def assign_tracks(truth: FloatArray, tracks: FloatArray, cutoff: float) -> FrameAssignment:
    """Minimum total distance assignment of ``tracks`` (m, 2) to ``truth`` (n, 2), <= cutoff."""
    if len(truth) == 0 or len(tracks) == 0:
        empty = np.empty(0, dtype=np.int64)
        return FrameAssignment(empty, empty)
    rows, cols = _assignment(lambda d: _cutoff_cost(d, cutoff), truth, tracks, cutoff)
    ok = np.linalg.norm(truth[rows] - tracks[cols], axis=1) <= cutoff
    return FrameAssignment(rows[ok], cols[ok])


def _cutoff_cost(distance: FloatArray, cutoff: float) -> FloatArray:
    """A pair beyond the cutoff costs more than any set of real pairs, and is dropped."""
    beyond = cutoff * (min(distance.shape) + 1) + 1.0
    return np.where(distance <= cutoff, distance, beyond)


def _dense_costs(truth: FloatArray, estimates: FloatArray, cutoff: float, c: float,
                 p: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A dense frame's distances, cutoff costs and GOSPA's ``min(d, c)^p`` (each (n, m))
    from the truth (n, 4) and track (m, 4) tables: the compiled loop where it runs (p = 2,
    uav_observer/metrics_loops.py), else the array forms; the same bits either way."""
    if p == 2.0 and _loop_agrees():
        return frame_costs()[0](truth, estimates, cutoff, c)
    distance = _distances(truth[:, :2], estimates[:, :2])
    return distance, _cutoff_cost(distance, cutoff), np.minimum(distance, c) ** p


@functools.cache
def _loop_agrees() -> bool:
    """Whether the loop is compiled and, on seeded probes run once per process (which also
    compile or load it), gives the array forms' bytes."""
    kernel, compiled = frame_costs()
    if not compiled:
        return False
    for seed in range(3):
        rng = np.random.default_rng([seed, 7])
        truth, estimates = rng.normal(0.0, 2.0, (7, 4)), rng.normal(0.0, 2.0, (5, 4))
        estimates[seed, 0] = np.nan
        got = kernel(truth, estimates, 2.0, 2.0)
        distance = _distances(truth[:, :2], estimates[:, :2])
        want = (distance, _cutoff_cost(distance, 2.0), np.minimum(distance, 2.0) ** 2.0)
        # and the pairs' squared errors, against their array form
        pairs = _assign_dense(distance, want[1], 2.0)
        error = truth[pairs.truth_index] - estimates[pairs.track_index]
        rows, cols = linear_sum_assignment(want[1])
        errors = (*pair_errors()[0](truth, estimates, rows, cols, distance, 2.0),
                  disc_contains()[0](truth, 0.5, -0.5, 4.0))
        wanted = (pairs.truth_index, pairs.track_index,
                  np.array([(error[:, :2] ** 2).sum(), (error[:, 2:] ** 2).sum()]),
                  Disc(0.5, -0.5, 2.0).contains(truth[:, :2]))
        if any(a.shape != b.shape or a.tobytes() != b.tobytes()
               for a, b in zip((*got, *errors), (*want, *wanted), strict=True)):
            return False
    return True


def _assign_dense(distance: FloatArray, cost: FloatArray, cutoff: float) -> FrameAssignment:
    """:func:`assign_tracks` of a dense frame from its distance matrix (n, m) and its
    cutoff costs: the same solve on the same costs, and a pair's distance is the matrix's
    (the same bits)."""
    rows, cols = linear_sum_assignment(cost)
    ok = distance[rows, cols] <= cutoff
    return FrameAssignment(rows[ok].astype(np.int64, copy=False),
                           cols[ok].astype(np.int64, copy=False))


def _gospa_dense(capped: FloatArray, m: int, c: float, p: float) -> float:
    """:func:`gospa` of a dense frame from its costs ``min(d, c)^p`` (n, m), ``m``
    estimates (the matrix has no columns to count when n is 0); a pair's cost is the
    matrix's, as :func:`gospa` computes it."""
    n = len(capped)
    total = c**p / 2.0 * abs(n - m)
    if n and m:
        rows, cols = linear_sum_assignment(capped)
        paired = capped[rows, cols]
        total += float(paired.sum()) + c**p * (min(n, m) - len(rows))
    return float(total ** (1.0 / p))


def _frame_pairs(truth: FloatArray, estimates: FloatArray,
                 costs: tuple[FloatArray, FloatArray, FloatArray] | None, cutoff: float
                 ) -> tuple[FrameAssignment, float, float]:
    """The frame's assignment and the sums of its pairs' squared position and velocity
    errors: a dense frame's (``costs`` from :func:`_dense_costs`) through the compiled
    loop where it runs (the same pairs and sums), else in array form."""
    if costs is not None and _loop_agrees():
        rows, cols = linear_sum_assignment(costs[1])
        truth_index, track_index, sums = pair_errors()[0](truth, estimates, rows, cols,
                                                          costs[0], cutoff)
        return FrameAssignment(truth_index, track_index), float(sums[0]), float(sums[1])
    pairs = (_assign_dense(costs[0], costs[1], cutoff) if costs is not None
             else assign_tracks(truth[:, :2], estimates[:, :2], cutoff))
    error = truth[pairs.truth_index] - estimates[pairs.track_index]
    return pairs, float((error[:, :2] ** 2).sum()), float((error[:, 2:] ** 2).sum())


def _truth_table(obstacles: Sequence[ObstacleTruth]) -> FloatArray:
    """Rows (x, y, vx, vy) (n, 4), contiguous: copied out of the frame's table the sensor
    model built already (uav_observer.truth_table, read-only). Always a copy, so the
    compiled loops see one kind of array (numba compiles a read-only one apart)."""
    return np.array(truth_table(obstacles)[0], order="C")


def _track_table(tracks: Sequence[Track]) -> FloatArray:
    return np.array([(k.x, k.y, k.vx, k.vy) for k in tracks], dtype=np.float64).reshape(-1, 4)


class TrackingMetrics:
    """Accumulates the metrics of the module docstring over frames."""

    def __init__(self, cutoff: float = 2.0, c: float = 2.0, p: float = 2.0) -> None:
        self.cutoff = cutoff
        """Assignment cutoff (m)."""
        self.c = c
        self.p = p
        self._frames = 0
        self._pairs = 0
        self._position_sq = 0.0
        self._velocity_sq = 0.0
        self._gospa = 0.0
        self._id_switches = 0
        self._false_tracks = 0
        self._missed_targets = 0
        self._last_track_of: dict[int, int] = {}

    def add(
        self,
        truth_obstacles: Sequence[ObstacleTruth],
        tracks: Sequence[Track],
        visible_ids: Collection[int],
    ) -> None:
        """One frame: the truth, the published tracks, the ids of the obstacles in view."""
        self._add(truth_obstacles, _truth_table(truth_obstacles), tracks,
                  [o.id in visible_ids for o in truth_obstacles])

    def add_in_view(
        self,
        truth_obstacles: Sequence[ObstacleTruth],
        tracks: Sequence[Track],
        footprint: Footprint,
    ) -> None:
        """:meth:`add` with the obstacles in view those whose centre ``footprint`` holds
        (``visible_obstacle_ids``), found on the truth table the frame builds anyway."""
        truth = _truth_table(truth_obstacles)
        if not len(truth):
            in_view = []
        elif type(footprint) is Disc and _loop_agrees():
            in_view = disc_contains()[0](truth, footprint.x, footprint.y,
                                         footprint.radius**2).tolist()
        else:
            in_view = footprint.contains(truth[:, :2]).tolist()
        self._add(truth_obstacles, truth, tracks, in_view)

    def _add(self, truth_obstacles: Sequence[ObstacleTruth], truth: FloatArray,
             tracks: Sequence[Track], in_view: list[bool]) -> None:
        confirmed = [k for k in tracks if k.status == TrackStatus.CONFIRMED]
        estimates = _track_table(confirmed)
        # one distance matrix serves both assignments while the frame is dense
        dense = 0 < len(truth) * len(estimates) <= DENSE_PAIRS
        costs = _dense_costs(truth, estimates, self.cutoff, self.c, self.p) if dense else None
        pairs, position_sq, velocity_sq = _frame_pairs(truth, estimates, costs, self.cutoff)
        self._frames += 1
        self._pairs += len(pairs.truth_index)
        self._position_sq += position_sq
        self._velocity_sq += velocity_sq
        truth_index = pairs.truth_index.tolist()
        last_track_of, switches = self._last_track_of, 0
        for i, j in zip(truth_index, pairs.track_index.tolist(), strict=True):
            truth_id, track_id = truth_obstacles[i].id, confirmed[j].id
            last = last_track_of.get(truth_id)
            switches += last is not None and last != track_id
            last_track_of[truth_id] = track_id
        self._id_switches += switches
        self._false_tracks += len(confirmed) - len(truth_index)
        assigned = set(truth_index)
        # in view, or tracked: in truth order; a target in view and not tracked is missed
        accountable = [i for i, seen in enumerate(in_view) if seen or i in assigned]
        self._missed_targets += sum(1 for i, seen in enumerate(in_view)
                                    if seen and i not in assigned)
        if costs is not None:  # every row accountable (the usual frame): no copy to take
            capped = costs[2] if len(accountable) == len(truth) else costs[2][accountable]
            self._gospa += _gospa_dense(capped, len(estimates), self.c, self.p)
        else:
            self._gospa += gospa(truth[accountable, :2], estimates[:, :2], self.c, self.p)

    def summary(self) -> dict[str, float]:
        """``pos_rmse`` (m), ``vel_rmse`` (m/s), ``gospa`` (m, mean per frame), ``id_switches``
        (count), ``false_track_rate`` and ``missed_target_rate`` (per frame).

        RMSEs are NaN when no pair was ever assigned; rates are NaN before any frame.
        """
        frames = self._frames if self._frames else math.nan
        pairs = self._pairs if self._pairs else math.nan
        return {
            "pos_rmse": math.sqrt(self._position_sq / pairs),
            "vel_rmse": math.sqrt(self._velocity_sq / pairs),
            "gospa": self._gospa / frames,
            "id_switches": float(self._id_switches),
            "false_track_rate": self._false_tracks / frames,
            "missed_target_rate": self._missed_targets / frames,
        }
