"""Chi-square gating and global nearest neighbour assignment."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.stats import chi2

from uav_observer.association import (
    DENSE_LIMIT,
    Association,
    GatedPairs,
    GlobalNearestNeighbour,
    _components,
    _solve,
    _solve_by_component,
    _solve_dense,
    assign_gated,
    band_pairs,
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
    rows, cols = _solve_dense(pairs.track_index, pairs.detection_index, pairs.cost,
                              len(tracks), len(detections))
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


def lsa_reference(pairs: GatedPairs) -> list[tuple[int, int]]:
    """The assignment of one dense problem over all gated pairs, by the solver itself."""
    ti, dj = pairs.track_index, pairs.detection_index
    rows_u, rows = np.unique(ti, return_inverse=True)
    cols_u, cols = np.unique(dj, return_inverse=True)
    matrix = np.full((rows_u.size, cols_u.size), 1e9)
    matrix[rows, cols] = pairs.cost
    r, c = linear_sum_assignment(matrix)
    ok = matrix[r, c] < 1e9
    return sorted(zip(rows_u[r[ok]].tolist(), cols_u[c[ok]].tolist(), strict=True))


def pairs_of(association: Association) -> list[tuple[int, int]]:
    return sorted(zip(association.track_index.tolist(), association.detection_index.tolist(),
                      strict=True))


@pytest.mark.parametrize("seed", range(6))
def test_crowded_frames_get_the_solvers_assignment(seed: int) -> None:
    """Shortcuts (a matching taken as it is, one-row components, components found in
    Python or by scipy) give what one solve of the whole problem gives."""
    rng = np.random.default_rng(seed)
    n = [8, 30, 150, 400, 60, 250][seed]
    points = rng.uniform(0.0, 2.0 * np.sqrt(n), (n, 2))
    tracks = tracks_at([tuple(p) for p in points.tolist()], sigma=0.3)
    detections = Detections.from_points(np.concatenate((
        points + rng.normal(0, 0.15, points.shape), rng.uniform(0, 2.0 * np.sqrt(n), (n // 4, 2)))))
    gate = GlobalNearestNeighbour.from_probability(0.99).gate
    pairs = gate_pairs(tracks, detections, MODEL, gate)
    shared = int((np.bincount(pairs.track_index)[pairs.track_index] > 1).sum())
    assert shared > 0  # crowded: some track sees two detections
    got = assign_gated(pairs, len(tracks), len(detections))
    assert np.all(np.diff(got.track_index) > 0)
    assert pairs_of(got) == lsa_reference(pairs)


def test_a_matching_is_the_assignment() -> None:
    tracks = tracks_at([(0.0, 0.0), (5.0, 0.0), (10.0, 0.0)], 0.2)
    detections = Detections.from_points(np.array([[10.1, 0.0], [0.1, 0.0], [5.0, 0.1]]))
    pairs = gate_pairs(tracks, detections, MODEL, 9.21)
    got = assign_gated(pairs, 3, 3)
    assert got.track_index.tolist() == [0, 1, 2]
    assert got.detection_index.tolist() == [1, 2, 0]


def test_one_row_problems_take_the_least_cost_and_ties_go_to_the_solver() -> None:
    assert _solve([4, 4, 4], [0, 1, 2], [3.0, 1.0, 2.0]) == ([4], [1])
    assert _solve([1, 2], [7, 7], [0.5, -0.5]) == ([2], [7])
    tied = _solve([4, 4], [0, 1], [1.0, 1.0])
    matrix = np.array([[1.0, 1.0]])
    r, c = linear_sum_assignment(matrix)
    assert tied == ([4], [int(c[0])])


@pytest.mark.parametrize("seed", range(8))
def test_the_compiled_problem_gives_pythons_assignment(seed: int) -> None:
    # small problems as a frame makes them, one-row ones and ties included
    rng = np.random.default_rng(seed)
    n_t, n_d = int(rng.integers(1, 7)), int(rng.integers(1, 7))
    pairs = {(int(i), int(j)) for i, j in zip(rng.integers(0, n_t, 9), rng.integers(0, n_d, 9),
                                              strict=True)}
    ti, dj = (np.array(v, dtype=np.int64) for v in zip(*sorted(pairs), strict=True))
    cost = rng.choice([0.5, 1.0, 1.5], ti.size)
    rows, cols = _solve_dense(ti, dj, cost, n_t, n_d)
    want = _solve(ti.tolist(), dj.tolist(), cost.tolist())
    assert (rows.tolist(), cols.tolist()) == want
    for k in range(ti.size):  # one row of the same problem
        one = _solve_dense(np.full(3, ti[k]), np.arange(3), np.roll([0.5, 0.7, 0.5], k), n_t, 3)
        assert (one[0].tolist(), one[1].tolist()) == _solve([int(ti[k])] * 3, [0, 1, 2],
                                                            np.roll([0.5, 0.7, 0.5], k).tolist())
    nan_first = _solve_dense(np.zeros(2, dtype=np.int64), np.arange(2), np.array([np.nan, 0.5]),
                             1, 2)
    assert (nan_first[0].tolist(), nan_first[1].tolist()) == _solve([0, 0], [0, 1],
                                                                    [float("nan"), 0.5])


def test_band_pairs_are_the_pairs_within_each_half_width() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.uniform(0, 10, (200, 2)), rng.uniform(0, 10, (150, 2))
    half = rng.uniform(0.1, 1.0, 200)
    ti, dj = band_pairs(a, b, half)
    near = np.abs(a[:, None, :] - b[None, :, :]).max(axis=2) <= half[:, None]
    assert set(zip(ti.tolist(), dj.tolist(), strict=True)) == set(
        zip(*(index.tolist() for index in np.nonzero(near)), strict=True))
    assert np.all(np.diff(ti) >= 0)


@pytest.mark.parametrize("edges", [40, 250])
def test_components_are_scipys_connected_components(edges: int) -> None:
    rng = np.random.default_rng(edges)
    ti = rng.integers(0, edges, edges)
    dj = rng.integers(0, edges, edges)
    groups = _components(ti, dj, edges)
    assert sorted(k for g in groups for k in g) == list(range(edges))
    graph = coo_matrix((np.ones(edges), (ti, edges + dj)), shape=(2 * edges, 2 * edges))
    labels = connected_components(graph, directed=False)[1][ti]
    assert sorted(sorted(g) for g in groups) == sorted(
        np.flatnonzero(labels == label).tolist() for label in np.unique(labels))


def test_by_component_keeps_every_lonely_pair() -> None:
    ti = np.array([0, 1, 1, 2], dtype=np.int64)
    dj = np.array([0, 1, 2, 3], dtype=np.int64)
    pairs = GatedPairs(ti, dj, np.zeros(4), np.array([0.1, 0.5, 0.2, 0.3]))
    rows, cols = _solve_by_component(pairs, 3)
    assert sorted(zip(rows.tolist(), cols.tolist(), strict=True)) == [(0, 0), (1, 2), (2, 3)]
