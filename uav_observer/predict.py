"""Stage 1, predict: every track moves one step of the motion model.

Vectorised over tracks; the same equations as filterpy's ``KalmanFilter.predict``
(the tests check the two agree to 1e-9). With ``bounds`` a prior that crosses the line
where the world mirrors obstacles (r from a border) is reflected back across it, as
world_sim folds trajectories: that axis's position is mirrored and its velocity and
acceleration flip sign, so the covariance becomes J P J with J = -1 on those entries.
"""

from __future__ import annotations

import numpy as np

from protocol.border import fold
from uav_observer.kalman import FloatArray, MotionModel
from uav_observer.kalman_kernel import compiled, predict_kernel
from uav_observer.tracks import TrackSet

__all__ = ["predict_arrays", "predict_tracks", "reflect"]


def predict_tracks(tracks: TrackSet, model: MotionModel,
                   bounds: tuple[float, float] | None = None) -> TrackSet:
    """Prior of each track after ``model.dt`` seconds, reflected inside the map
    ``bounds`` = (width, height) (m) when given."""
    if len(tracks) == 0:
        return tracks
    if compiled():
        x, P = predict_kernel(tracks.x, tracks.P, model.F, model.Q)
        if len(tracks) == 1:  # numpy takes one row times F^T as a vector-matrix product
            x = tracks.x @ model.F.T
    else:
        x, P = predict_arrays(tracks.x, tracks.P, model)
    if bounds is not None:
        x, P = reflect(x, P, tracks.radius, bounds)
    return TrackSet(tracks.ids, x, P, tracks.radius, tracks.hits, tracks.history, tracks.misses,
                    tracks.age, tracks.confirmed, tracks.z)


def predict_arrays(x: FloatArray, P: FloatArray, model: MotionModel
                   ) -> tuple[FloatArray, FloatArray]:
    """The prior of states ``x`` (n, d) and covariances ``P`` (n, d, d), in array form."""
    # x = F x, for each row
    x_prior = x @ model.F.T
    # P = F P F^T + Q
    return x_prior, model.F @ P @ model.F.T + model.Q


def reflect(x: FloatArray, P: FloatArray, radius: FloatArray,
             bounds: tuple[float, float]) -> tuple[FloatArray, FloatArray]:
    """States ``(n, d)`` and covariances ``(n, d, d)`` folded into [r, size - r] per axis
    as the world folds obstacles (protocol.border)."""
    d = x.shape[1]
    for axis, size in enumerate(bounds):
        lo, hi = radius, size - radius
        if not ((x[:, axis] < lo) | (x[:, axis] > hi)).any():
            continue
        x = x.copy()
        x[:, axis], flipped = fold(x[:, axis], lo, hi)
        sign = np.where(flipped, -1.0, 1.0)
        x[:, axis + 2::2] *= sign[:, None]  # velocity (and acceleration) of this axis
        j = np.ones((len(x), d))
        j[:, axis::2] = sign[:, None]
        P = P * j[:, :, None] * j[:, None, :]
    return x, P
