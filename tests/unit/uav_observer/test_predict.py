"""Vectorised prediction against filterpy's KalmanFilter.predict."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from uav_observer.kalman import Kinematics, reference_filter
from uav_observer.predict import predict_tracks
from uav_observer.tracks import TrackSet

MakeTracks = Callable[[np.random.Generator, int, int], TrackSet]


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_predict_agrees_with_filterpy(kind: str, make_tracks: MakeTracks) -> None:
    kin = Kinematics(kind)  # type: ignore[arg-type]
    model = kin.motion_model(0.1)
    tracks = make_tracks(np.random.default_rng(1), 7, kin.dim)
    predicted = predict_tracks(tracks, model)
    for i in range(len(tracks)):
        kf = reference_filter(model, tracks.x[i], tracks.P[i])
        kf.predict()
        np.testing.assert_allclose(predicted.x[i], kf.x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(predicted.P[i], kf.P, rtol=0, atol=1e-9)
    # bookkeeping untouched, input not modified
    np.testing.assert_array_equal(predicted.ids, tracks.ids)
    assert not np.array_equal(predicted.x, tracks.x)


def test_predict_moves_at_constant_velocity(make_tracks: MakeTracks) -> None:
    model = Kinematics().motion_model(0.5)
    tracks = TrackSet.empty(4).concat(make_tracks(np.random.default_rng(2), 1, 4))
    x0 = tracks.x[0]
    x1 = predict_tracks(tracks, model).x[0]
    np.testing.assert_allclose(x1, [x0[0] + 0.5 * x0[2], x0[1] + 0.5 * x0[3], x0[2], x0[3]])


def test_predict_of_no_tracks_is_no_tracks() -> None:
    assert len(predict_tracks(TrackSet.empty(4), Kinematics().motion_model(0.1))) == 0


def test_track_arrays_are_read_only(make_tracks: MakeTracks) -> None:
    tracks = make_tracks(np.random.default_rng(3), 2, 4)
    with pytest.raises(ValueError, match="read-only"):
        tracks.x[0, 0] = 1.0


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_a_prior_across_the_mirror_line_is_folded_back_as_the_world_folds_it(
        kind: str, make_tracks: MakeTracks) -> None:
    kin = Kinematics(kind)  # type: ignore[arg-type]
    model = kin.motion_model(0.1)
    x = np.zeros((3, kin.dim))
    x[:, :4] = [[0.30, 5.0, -2.0, 0.5],   # out through the left side (r = 0.25)
                [5.0, 9.70, 0.3, 1.5],    # out through the top (10 - r = 9.75)
                [5.0, 5.0, 1.0, 1.0]]     # stays inside
    if kin.dim == 6:
        x[:, 4:] = [0.5, -0.4]
    tracks = dataclasses.replace(make_tracks(np.random.default_rng(4), 3, kin.dim), x=x)
    free = predict_tracks(tracks, model)
    folded = predict_tracks(tracks, model, (10.0, 10.0))
    assert free.x[0, 0] < 0.25
    assert free.x[1, 1] > 9.75
    for i, axis, line in ((0, 0, 0.25), (1, 1, 9.75)):
        sign = np.ones(kin.dim)
        sign[axis::2] = -1.0  # position, velocity (and acceleration) of the crossed axis
        expected = free.x[i] * sign
        expected[axis] = 2.0 * line - free.x[i, axis]
        np.testing.assert_allclose(folded.x[i], expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(folded.P[i], free.P[i] * np.outer(sign, sign), rtol=0,
                                   atol=1e-12)
    np.testing.assert_array_equal(folded.x[2], free.x[2])
    np.testing.assert_array_equal(folded.P[2], free.P[2])
