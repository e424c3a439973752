"""Stage 1, predict: every track moves one step of the motion model.

Vectorised over tracks; the same equations as filterpy's ``KalmanFilter.predict``
(the tests check the two agree to 1e-9).
"""

from __future__ import annotations

from uav_observer.kalman import MotionModel
from uav_observer.tracks import TrackSet

__all__ = ["predict_tracks"]


def predict_tracks(tracks: TrackSet, model: MotionModel) -> TrackSet:
    """Prior of each track after ``model.dt`` seconds."""
    if len(tracks) == 0:
        return tracks
    # x = F x, for each row
    x = tracks.x @ model.F.T
    # P = F P F^T + Q
    P = model.F @ tracks.P @ model.F.T + model.Q
    return TrackSet(tracks.ids, x, P, tracks.radius, tracks.hits, tracks.history, tracks.misses,
                    tracks.age, tracks.confirmed, tracks.z)
