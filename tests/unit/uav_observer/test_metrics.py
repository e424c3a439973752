"""Tracking metrics: assignment, RMSE, GOSPA, id switches, false and missed rates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol.messages import ObstacleTruth, Track, TrackStatus
from uav_observer.metrics import TrackingMetrics, assign_tracks, gospa


def truth(i: int, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> ObstacleTruth:
    return ObstacleTruth(i, x, y, vx, vy, 0.25)


def track(i: int, x: float, y: float, vx: float = 0.0, vy: float = 0.0,
          status: TrackStatus = TrackStatus.CONFIRMED) -> Track:
    return Track(i, x, y, vx, vy, (0.0,) * 16, 0.25, status)


def test_perfect_tracks_score_zero() -> None:
    metrics = TrackingMetrics()
    world = (truth(0, 1.0, 1.0, 0.5, 0.0), truth(1, 4.0, 2.0, 0.0, -1.0))
    for _ in range(3):
        metrics.add(world, [track(10 + o.id, o.x, o.y, o.vx, o.vy) for o in world], {0, 1})
    assert metrics.summary() == {"pos_rmse": 0.0, "vel_rmse": 0.0, "gospa": 0.0,
                                 "id_switches": 0.0, "false_track_rate": 0.0,
                                 "missed_target_rate": 0.0}


def test_gospa_hand_computed() -> None:
    # one pair 1 m apart, one truth unmatched: 1^2 + c^2/2 = 1 + 2 -> sqrt(3)
    assert gospa(np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([[1.0, 0.0]])) == pytest.approx(
        math.sqrt(3.0))
    # a pair 3 m apart (beyond c = 2) is a miss plus a false track: 2 * c^2/2 = 4 -> 2
    assert gospa(np.array([[0.0, 0.0]]), np.array([[3.0, 0.0]])) == pytest.approx(2.0)
    # pairs 0.3 m and 0.4 m: sqrt(0.09 + 0.16) = 0.5
    assert gospa(np.array([[0.0, 0.0], [5.0, 5.0]]),
                 np.array([[5.0, 5.4], [0.3, 0.0]])) == pytest.approx(0.5)
    assert gospa(np.empty((0, 2)), np.empty((0, 2))) == 0.0


def test_rmse_over_assigned_pairs() -> None:
    metrics = TrackingMetrics()
    metrics.add((truth(0, 0.0, 0.0, 1.0, 0.0), truth(1, 5.0, 0.0)),
                [track(1, 0.3, 0.4, 1.0, 1.0), track(2, 5.0, 0.0)], {0, 1})
    summary = metrics.summary()
    # position errors 0.5 and 0: sqrt((0.25 + 0) / 2)
    assert summary["pos_rmse"] == pytest.approx(math.sqrt(0.125))
    assert summary["vel_rmse"] == pytest.approx(math.sqrt(0.5))


def test_an_id_switch_is_counted_once() -> None:
    metrics = TrackingMetrics()
    world = (truth(0, 0.0, 0.0),)
    for track_id in (1, 1, 2, 2, 2):
        metrics.add(world, [track(track_id, 0.1, 0.0)], {0})
    assert metrics.summary()["id_switches"] == 1.0


def test_false_and_missed_rates_per_frame() -> None:
    metrics = TrackingMetrics()
    world = (truth(0, 0.0, 0.0), truth(1, 5.0, 5.0), truth(2, 30.0, 30.0))
    # frame 1: a false track far from everything, obstacle 1 visible and missed
    metrics.add(world, [track(1, 0.0, 0.1), track(2, 15.0, 15.0)], {0, 1})
    # frame 2: all fine; obstacle 2 is not visible, so not missed; a tentative track is ignored
    metrics.add(world, [track(1, 0.0, 0.1), track(3, 5.0, 5.0),
                        track(4, 20.0, 20.0, status=TrackStatus.TENTATIVE)], {0, 1})
    summary = metrics.summary()
    assert summary["false_track_rate"] == pytest.approx(0.5)
    assert summary["missed_target_rate"] == pytest.approx(0.5)
    # frame 1 GOSPA: pair 0.1 m, one miss, one false: sqrt(0.01 + 4) ; frame 2: 0.1
    assert summary["gospa"] == pytest.approx((math.sqrt(4.01) + 0.1) / 2)


def test_assignment_respects_the_cutoff() -> None:
    pairs = assign_tracks(np.array([[0.0, 0.0], [10.0, 0.0]]),
                          np.array([[10.5, 0.0], [3.0, 0.0]]), cutoff=2.0)
    assert pairs.truth_index.tolist() == [1]
    assert pairs.track_index.tolist() == [0]


def test_empty_summary_is_nan() -> None:
    assert all(math.isnan(v) for k, v in TrackingMetrics().summary().items()
               if k != "id_switches")


@pytest.mark.parametrize("seed", range(6))
def test_grouped_assignment_equals_the_dense_one(seed: int,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    # large frames are solved per group of points within the cutoff: same answer
    from uav_observer import metrics

    rng = np.random.default_rng(seed)
    truth = rng.uniform(0.0, 40.0, size=(90, 2))
    estimates = np.concatenate([truth[:70] + rng.normal(0.0, 0.6, size=(70, 2)),
                                rng.uniform(0.0, 40.0, size=(15, 2))])
    assert len(truth) * len(estimates) > metrics.DENSE_PAIRS
    grouped_gospa = gospa(truth, estimates)
    grouped = assign_tracks(truth, estimates, 2.0)
    monkeypatch.setattr(metrics, "DENSE_PAIRS", 10**9)
    assert grouped_gospa == pytest.approx(gospa(truth, estimates), rel=1e-12)
    dense = assign_tracks(truth, estimates, 2.0)
    assert sorted(zip(grouped.truth_index, grouped.track_index, strict=True)) == sorted(
        zip(dense.truth_index, dense.track_index, strict=True))
    assert len(dense.truth_index) >= 60  # most noisy copies are assigned to their truth


def _reference_summary(frames: list[tuple[tuple[ObstacleTruth, ...], tuple[Track, ...],
                                          frozenset[int]]]) -> dict[str, float]:
    """The metrics from the public assign_tracks and gospa, frame by frame, as written
    from the module docstring (no shared distance matrix)."""
    n = pairs = switches = false = missed = 0
    position = velocity = total = 0.0
    last: dict[int, int] = {}
    for world, tracks, seen in frames:
        confirmed = [k for k in tracks if k.status == TrackStatus.CONFIRMED]
        t = np.array([(o.x, o.y, o.vx, o.vy) for o in world]).reshape(-1, 4)
        e = np.array([(k.x, k.y, k.vx, k.vy) for k in confirmed]).reshape(-1, 4)
        got = assign_tracks(t[:, :2], e[:, :2], 2.0)
        error = t[got.truth_index] - e[got.track_index]
        n, pairs = n + 1, pairs + len(got.truth_index)
        position += float((error[:, :2] ** 2).sum())
        velocity += float((error[:, 2:] ** 2).sum())
        for i, j in zip(got.truth_index.tolist(), got.track_index.tolist(), strict=True):
            switches += last.get(world[i].id, confirmed[j].id) != confirmed[j].id
            last[world[i].id] = confirmed[j].id
        false += len(confirmed) - len(got.truth_index)
        assigned = set(got.truth_index.tolist())
        missed += sum(1 for i, o in enumerate(world) if o.id in seen and i not in assigned)
        keep = [i for i, o in enumerate(world) if o.id in seen or i in assigned]
        total += gospa(t[keep, :2], e[:, :2])
    return {"pos_rmse": math.sqrt(position / pairs), "vel_rmse": math.sqrt(velocity / pairs),
            "gospa": total / n, "id_switches": float(switches),
            "false_track_rate": false / n, "missed_target_rate": missed / n}


@pytest.mark.parametrize("seed", range(4))
def test_a_frame_s_shared_distances_give_the_reference_metrics_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(60):
        n = int(rng.integers(0, 12))
        world = tuple(truth(i, *rng.uniform(0.0, 10.0, 2), *rng.normal(0.0, 1.0, 2))
                      for i in range(n))
        tracks = tuple(track(100 + i, o.x + rng.normal(0.0, 0.8), o.y + rng.normal(0.0, 0.8),
                             o.vx, o.vy, list(TrackStatus)[int(rng.integers(0, 2))])
                       for i, o in enumerate(world) if rng.random() < 0.8)
        clutter = tuple(track(200 + i, *rng.uniform(0.0, 10.0, 2))
                        for i in range(int(rng.integers(0, 3))))
        seen = frozenset(o.id for o in world if rng.random() < 0.7)
        frames.append((world, tracks + clutter, seen))
    metrics = TrackingMetrics()
    for frame in frames:
        metrics.add(*frame)
    assert metrics.summary() == _reference_summary(frames)


def test_distances_are_numpy_s_norm_bit_for_bit() -> None:
    from uav_observer.metrics import _distances

    rng = np.random.default_rng(3)
    for scale in (1e-3, 1.0, 1e3):
        a, b = rng.normal(0.0, scale, (17, 2)), rng.normal(0.0, scale, (9, 2))
        norm = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
        assert _distances(a, b).tobytes() == norm.tobytes()


def test_in_view_from_a_footprint_is_add_with_the_visible_ids() -> None:
    from uav_observer.footprint import Disc
    from uav_observer.sensor import visible_obstacle_ids

    rng = np.random.default_rng(5)
    by_ids, by_footprint = TrackingMetrics(), TrackingMetrics()
    for _ in range(40):
        world = tuple(truth(i, *rng.uniform(0.0, 10.0, 2), *rng.normal(0.0, 1.0, 2))
                      for i in range(int(rng.integers(0, 10))))
        tracks = tuple(track(100 + i, o.x + rng.normal(0.0, 0.5), o.y + rng.normal(0.0, 0.5))
                       for i, o in enumerate(world) if rng.random() < 0.8)
        cx, cy = rng.uniform(2.0, 8.0, 2).tolist()
        footprint = Disc(cx, cy, float(rng.uniform(1.0, 5.0)))
        by_ids.add(world, tracks, visible_obstacle_ids(world, footprint))
        by_footprint.add_in_view(world, tracks, footprint)
    assert by_footprint.summary() == by_ids.summary()
    assert by_ids.summary()["missed_target_rate"] > 0.0
