"""Vectorised Kalman update against filterpy; hit/miss bookkeeping and M-of-N confirmation."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from uav_observer.association import Association
from uav_observer.kalman import Kinematics, reference_filter, reference_update
from uav_observer.sensor import Detections
from uav_observer.tracks import TrackManagement, TrackSet
from uav_observer.update import kalman_update, update_tracks

MakeTracks = Callable[[np.random.Generator, int, int], TrackSet]


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_kalman_update_agrees_with_filterpy(kind: str, make_tracks: MakeTracks) -> None:
    kin = Kinematics(kind, position_noise=0.2)  # type: ignore[arg-type]
    model = kin.motion_model(0.1)
    rng = np.random.default_rng(10)
    tracks = make_tracks(rng, 6, kin.dim)
    z = tracks.x[:, :2] + rng.normal(size=(6, 2))
    x, P = kalman_update(tracks.x, tracks.P, z, model)
    for i in range(6):
        kf = reference_filter(model, tracks.x[i], tracks.P[i])
        reference_update(kf, z[i], model)
        np.testing.assert_allclose(x[i], kf.x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(P[i], kf.P, rtol=0, atol=1e-9)


def association(rows: list[int], cols: list[int], n_t: int, n_d: int) -> Association:
    return Association(np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64), n_t, n_d)


def test_only_assigned_tracks_move(make_tracks: MakeTracks) -> None:
    model = Kinematics().motion_model(0.1)
    tracks = make_tracks(np.random.default_rng(11), 3, 4)
    detections = Detections.from_points(np.array([[0.0, 0.0], [1.0, 1.0]]), radius=0.5)
    updated = update_tracks(tracks, detections, association([2], [1], 3, 2), model,
                            TrackManagement())
    np.testing.assert_array_equal(updated.x[:2], tracks.x[:2])
    assert not np.allclose(updated.x[2], tracks.x[2])
    assert updated.hits.tolist() == [1, 1, 2]
    assert updated.misses.tolist() == [1, 1, 0]
    assert updated.age.tolist() == [2, 2, 2]
    # running mean of the radius: (0.25 + 0.5) / 2
    assert updated.radius.tolist() == [0.25, 0.25, 0.375]


def test_m_of_n_confirms_on_the_mth_hit_within_the_window(make_tracks: MakeTracks) -> None:
    model = Kinematics().motion_model(0.1)
    management = TrackManagement(confirm_hits=3, confirm_window=5)
    tracks = make_tracks(np.random.default_rng(12), 1, 4)   # born with one hit
    detections = Detections.from_points(tracks.x[:, :2])
    hit, miss = association([0], [0], 1, 1), association([], [], 1, 1)
    confirmed = []
    for step in (miss, hit, miss, hit):
        tracks = update_tracks(tracks, detections, step, model, management)
        confirmed.append(bool(tracks.confirmed[0]))
    # hits at ages 1, 3, 5: the third hit confirms
    assert confirmed == [False, False, False, True]
    assert bin(int(tracks.history[0])) == "0b10101"
