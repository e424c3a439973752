"""Chi-square gating and global nearest neighbour assignment."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from uav_observer.association import (
    DENSE_LIMIT,
    GlobalNearestNeighbour,
    _solve_dense,
    assign_gated,
    gate_pairs,
)
from uav_observer.kalman import Kinematics
from uav_observer.sensor import Detections
from uav_observer.tracks import TrackSet

MODEL = Kinematics(position_noise=0.0).motion_model(0.1)   # R = 1e-6 I: S = P block


def tracks_at(points: list[tuple[float, float]], sigma: float) -> TrackSet:
    n = len(points)
    x = np.zeros((n, 4))
    x[:, :2] = points
    P = np.broadcast_to(np.diag([sigma**2, sigma**2, 1.0, 1.0]), (n, 4, 4)).copy()
    ints = np.ones(n, dtype=np.int64)
    return TrackSet(np.arange(n, dtype=np.int64), x, P, np.full(n, 0.25), ints, ints.copy(),
                    np.zeros(n, dtype=np.int64), ints.copy(), np.zeros(n, dtype=np.bool_))


def test_gate_is_the_chi_square_quantile() -> None:
    gnn = GlobalNearestNeighbour.from_probability(0.99)
    assert gnn.gate == pytest.approx(chi2.ppf(0.99, 2))
    assert gnn.gate == pytest.approx(9.2103, abs=1e-4)


def test_a_detection_outside_the_gate_is_not_assigned() -> None:
    gnn = GlobalNearestNeighbour.from_probability(0.99)
    tracks = tracks_at([(0.0, 0.0)], sigma=1.0)
    radius = np.sqrt(gnn.gate)   # d2 = r^2 / sigma^2
    inside = gnn(tracks, Detections.from_points(np.array([[radius * 0.999, 0.0]])), MODEL)
    outside = gnn(tracks, Detections.from_points(np.array([[radius * 1.001, 0.0]])), MODEL)
    assert inside.detection_index.tolist() == [0]
    assert outside.detection_index.tolist() == []
    assert outside.unassigned_tracks().tolist() == [0]
    assert outside.unassigned_detections().tolist() == [0]


def test_global_assignment_beats_greedy_nearest_neighbour() -> None:
    # greedy would give T1 its nearest D1 and leave T0 with nothing in its gate
    tracks = tracks_at([(0.0, 0.0), (1.0, 0.0)], sigma=0.5)   # gate radius ~1.52 m
    detections = Detections.from_points(np.array([[0.9, 0.0], [1.95, 0.0]]))
    result = GlobalNearestNeighbour.from_probability(0.99)(tracks, detections, MODEL)
    assert result.track_index.tolist() == [0, 1]
    assert result.detection_index.tolist() == [0, 1]


def test_a_tight_track_keeps_its_detection_from_a_wide_one() -> None:
    # the wide track has the smaller d2, but the likelihood cost d2 + ln det S favours the tight
    tracks = TrackSet.empty(4).concat(tracks_at([(0.0, 0.0)], 0.1)).concat(
        tracks_at([(0.5, 0.0)], 2.0))
    detections = Detections.from_points(np.array([[0.15, 0.0]]))
    result = GlobalNearestNeighbour.from_probability(0.99)(tracks, detections, MODEL)
    assert result.track_index.tolist() == [0]


def test_large_problems_match_the_dense_solution() -> None:
    rng = np.random.default_rng(20)
    points = rng.uniform(0.0, 8.0, (120, 2))
    tracks = tracks_at([tuple(p) for p in points.tolist()], sigma=0.15)
    detections = Detections.from_points(
        np.concatenate((points + rng.normal(0, 0.1, points.shape), rng.uniform(0, 8, (30, 2)))))
    assert len(tracks) * len(detections) > DENSE_LIMIT
    gate = GlobalNearestNeighbour.from_probability(0.99).gate
    pairs = gate_pairs(tracks, detections, MODEL, gate)
    # k-d tree pre-gate finds exactly the brute-force gated pairs
    y = detections.positions[None, :, :] - points[:, None, :]
    brute = set(zip(*np.nonzero((y**2).sum(axis=2) / (0.15**2 + 1e-6) <= gate), strict=True))
    found = set(zip(pairs.track_index.tolist(), pairs.detection_index.tolist(), strict=True))
    assert found == {(int(i), int(j)) for i, j in brute}
    by_component = assign_gated(pairs, len(tracks), len(detections))
    rows, cols = _solve_dense(pairs.track_index, pairs.detection_index, pairs.cost)
    dense = sorted(zip(rows.tolist(), cols.tolist(), strict=True))
    assert sorted(zip(by_component.track_index.tolist(), by_component.detection_index.tolist(),
                      strict=True)) == dense
    assert len(dense) > 100


def test_no_tracks_or_no_detections_give_no_pairs() -> None:
    gnn = GlobalNearestNeighbour.from_probability(0.99)
    none = gnn(TrackSet.empty(4), Detections.from_points(np.ones((3, 2))), MODEL)
    assert none.unassigned_detections().tolist() == [0, 1, 2]
    empty = gnn(tracks_at([(0.0, 0.0)], 1.0), Detections.empty(), MODEL)
    assert empty.unassigned_tracks().tolist() == [0]
