"""Observers: ideal passthrough, and the sensor + tracker with rate, latency and clutter."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from protocol.messages import ObstacleTruth, TrackList, TrackStatus, VehicleState
from protocol.scenario import Scenario, SensorConfig, TrackerConfig
from uav_observer.observer import IdealObserver, TrackerObserver, make_observer

DT = 0.1
UAV = VehicleState(x=5.0, y=5.0, z=-12.0)
PERFECT: dict[str, Any] = {"position_noise": 0.0, "detection_probability": 1.0, "clutter_rate": 0.0}


def scenario(seed: int = 0, tracker: TrackerConfig | None = None, **sensor: Any) -> Scenario:
    return Scenario(seed=seed, sensor=SensorConfig(perception="tracker", **sensor),
                    tracker=tracker or TrackerConfig())


def cv_obstacles(t: float) -> tuple[ObstacleTruth, ...]:
    """Three constant-velocity obstacles that stay in the default 8 m footprint for 3 s."""
    spec = [((3.0, 4.0), (0.5, 0.2), 0.25), ((7.0, 6.0), (-0.4, 0.6), 0.3),
            ((5.0, 2.0), (0.1, -0.5), 0.2)]
    return tuple(ObstacleTruth(i, x + vx * t, y + vy * t, vx, vy, r)
                 for i, ((x, y), (vx, vy), r) in enumerate(spec))


def run(observer: TrackerObserver | IdealObserver, frames: int,
        obstacles: object = cv_obstacles) -> list[TrackList]:
    lists = []
    for tick in range(frames):
        truth = obstacles(tick * DT)  # type: ignore[operator]
        lists.append(observer.update(truth, UAV, tick, tick * DT))
    return lists


def by_id(tracks: TrackList) -> dict[int, tuple[float, float, float, float]]:
    return {k.id: (k.x, k.y, k.vx, k.vy) for k in tracks.tracks}


def test_ideal_observer_passes_the_truth() -> None:
    truth = cv_obstacles(1.0)
    tracks = IdealObserver().update(truth, UAV, 10, 1.0)
    assert (tracks.tick, tracks.t, tracks.source_tick, tracks.stamp_ns) == (10, 1.0, 10, 0)
    assert [k.id for k in tracks.tracks] == [0, 1, 2]
    for k, o in zip(tracks.tracks, truth, strict=True):
        assert (k.x, k.y, k.vx, k.vy, k.radius) == (o.x, o.y, o.vx, o.vy, o.radius)
        assert k.covariance == (0.0,) * 16
        assert k.status == TrackStatus.CONFIRMED


def test_make_observer_follows_perception() -> None:
    assert isinstance(make_observer(Scenario()), IdealObserver)
    assert isinstance(make_observer(scenario()), TrackerObserver)


def test_zero_noise_tracks_equal_the_truth_after_initiation() -> None:
    lists = run(TrackerObserver(scenario(**PERFECT)), 30)
    assert [len(tl.tracks) for tl in lists[:3]] == [0, 0, 3]   # confirmed on the 3rd hit
    final, truth = lists[-1], cv_obstacles(29 * DT)
    assert final.source_tick == 29
    assert final.stamp_ns == 0
    for k in final.tracks:
        o = min(truth, key=lambda o: math.hypot(o.x - k.x, o.y - k.y))
        assert (k.x, k.y) == pytest.approx((o.x, o.y), abs=1e-6)
        assert (k.vx, k.vy) == pytest.approx((o.vx, o.vy), abs=1e-4)
        assert k.radius == pytest.approx(o.radius)
        assert (k.hits, k.age, k.status) == (30, 30, TrackStatus.CONFIRMED)
        covariance = np.array(k.covariance).reshape(4, 4)
        np.testing.assert_allclose(covariance, covariance.T)
        assert np.all(np.linalg.eigvalsh(covariance) > 0)


def test_covariance_is_the_x_y_vx_vy_block() -> None:
    observer = TrackerObserver(scenario(**PERFECT))
    final = run(observer, 5)[-1]
    tracks = observer.state.tracker.tracks
    for k in final.tracks:
        i = int(np.flatnonzero(tracks.ids == k.id)[0])
        assert k.covariance == tuple(tracks.P[i, :4, :4].ravel().tolist())


def test_radius_is_the_mean_of_the_noisy_measurements() -> None:
    lists = run(TrackerObserver(scenario(radius_noise=0.05, **PERFECT)), 30)
    radii = sorted(k.radius for k in lists[-1].tracks)
    # mean of 30 draws: standard error 0.05 / sqrt(30) ~ 0.009
    assert radii == pytest.approx([0.2, 0.25, 0.3], abs=0.03)
    assert radii != pytest.approx([0.2, 0.25, 0.3], abs=1e-6)


def test_slow_sensor_republishes_the_last_list_between_frames() -> None:
    lists = run(TrackerObserver(scenario(rate=5.0, **PERFECT)), 12)
    assert [tl.source_tick for tl in lists] == [0, 0, 2, 2, 4, 4, 6, 6, 8, 8, 10, 10]
    assert [tl.tick for tl in lists] == list(range(12))
    for even, odd in zip(lists[4::2], lists[5::2], strict=True):
        assert odd.tracks == even.tracks
        assert odd.t == pytest.approx(even.t + DT)
    assert len(lists[4].tracks) == 3   # confirmed at the 3rd sensor frame (tick 4)


def test_latency_delays_the_tracks_by_whole_frames() -> None:
    lists = run(TrackerObserver(scenario(latency=0.3, **PERFECT)), 20)
    assert [tl.source_tick for tl in lists[:6]] == [0, 0, 0, 0, 1, 2]
    assert [len(tl.tracks) for tl in lists[:6]] == [0, 0, 0, 0, 0, 3]
    # the tracks describe the world at source_tick, not at tick
    final = lists[-1]
    assert final.source_tick == 16
    then = {(round(o.x, 6), round(o.y, 6)) for o in cv_obstacles(16 * DT)}
    assert {(round(k.x, 6), round(k.y, 6)) for k in final.tracks} == then


def test_clutter_alone_gives_no_confirmed_track_in_200_frames() -> None:
    observer = TrackerObserver(scenario(seed=7, clutter_rate=2.0))
    lists = run(observer, 200, obstacles=lambda t: ())
    assert all(tl.tracks == () for tl in lists)
    assert observer.state.tracker.next_id > 300   # clutter did start (tentative) tracks


def test_tentative_tracks_are_published_when_asked() -> None:
    config = TrackerConfig(publish_tentative=True)
    first = run(TrackerObserver(scenario(tracker=config, **PERFECT)), 1)[0]
    assert [k.status for k in first.tracks] == [TrackStatus.TENTATIVE] * 3


def test_a_target_leaving_the_footprint_is_deleted_after_k_misses() -> None:
    def leaving(t: float) -> tuple[ObstacleTruth, ...]:
        return (ObstacleTruth(0, 5.0 + 2.0 * t, 5.0, 2.0, 0.0, 0.25),)   # out past x = 13

    lists = run(TrackerObserver(scenario(**PERFECT)), 60, obstacles=leaving)
    last_inside = max(k for k in range(60) if 5.0 + 2.0 * k * DT <= 13.0)
    delete_misses = TrackerConfig().delete_misses
    present = [bool(tl.tracks) for tl in lists]
    assert present[last_inside + delete_misses - 1]
    assert not any(present[last_inside + delete_misses:])
    assert last_inside == 40


def test_same_seed_same_tracks_and_no_global_random_state() -> None:
    np.random.seed(123)
    before = np.random.get_state()[1].copy()  # type: ignore[index]
    a = run(TrackerObserver(scenario(seed=5)), 20)
    b = run(TrackerObserver(scenario(seed=5)), 20)
    c = run(TrackerObserver(scenario(seed=6)), 20)
    assert a == b
    assert a != c
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # type: ignore[index]


def test_package_exports_the_core_api() -> None:
    import uav_observer

    assert {"make_observer", "TrackerObserver", "IdealObserver", "Tracker",
            "TrackingMetrics", "sense"} <= set(uav_observer.__all__)
    assert all(hasattr(uav_observer, name) for name in uav_observer.__all__)
    assert "process" not in uav_observer.__all__   # the shell is not core API
    assert len(uav_observer.__all__) <= 15  # what a user needs; stages from their modules


def test_tracks_carry_their_last_raw_detection() -> None:
    """``Track.measurement`` is the associated detection: exact without noise, and with
    noise it differs from the filtered state by about the sensor's sigma, not more."""
    perfect = run(TrackerObserver(scenario(**PERFECT)), 10)[-1]
    truth = cv_obstacles(9 * DT)
    for k in perfect.tracks:
        o = min(truth, key=lambda o: math.hypot(o.x - k.x, o.y - k.y))
        assert k.measurement == pytest.approx((o.x, o.y), abs=1e-12)
    noisy = run(TrackerObserver(scenario(seed=3, position_noise=0.05,
                                         detection_probability=1.0, clutter_rate=0.0)), 40)
    gaps = [math.hypot(k.measurement[0] - k.x, k.measurement[1] - k.y)
            for tl in noisy[10:] for k in tl.tracks]
    assert len(gaps) > 60
    assert 0.005 < float(np.mean(gaps)) < 0.1  # the filter smooths the raw detections
