"""Stage 3, update: Kalman update of the tracks that got a detection; hit/miss bookkeeping.

The update is filterpy's ``KalmanFilter.update`` (Joseph form), vectorised over the
tracks (one without a detection keeps its prior); the tests check the two agree to 1e-9.
Every track then records a hit or a miss, and a tentative track with M hits in its last
N frames is confirmed.
The radius estimate is the running mean of the associated detections' radii.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uav_observer.association import Association
from uav_observer.kalman import MotionModel
from uav_observer.kalman_kernel import compiled, update_kernel
from uav_observer.sensor import Detections
from uav_observer.tracks import TrackManagement, TrackSet

__all__ = ["kalman_update", "update_tracks"]

FloatArray = NDArray[np.float64]

_COFACTOR_SIGN = np.array([[1.0, -1.0], [-1.0, 1.0]])


def kalman_update(
    x: FloatArray, P: FloatArray, z: FloatArray, model: MotionModel
) -> tuple[FloatArray, FloatArray]:
    """Posterior of k tracks, ``x`` (k, d), ``P`` (k, d, d), given positions ``z`` (k, 2)."""
    if not model.measures_position:
        return _kalman_update_any_h(x, P, z, model)
    R = model.R
    # y = z - H x, with H = [I 0]
    y = z - x[:, :2]
    # P H^T and S = H P H^T + R
    PHT = P[:, :, :2]
    S = P[:, :2, :2] + R
    # K = P H^T S^-1
    K = PHT @ _inverse_2x2(S)
    # x = x + K y
    x_post = x + (K @ y[:, :, None])[:, :, 0]
    # I - K H (K H is K in the first two columns, exactly)
    I_KH = model.identity - K @ model.H
    # K R, a scaling of K's columns when R is diagonal
    KR = K @ R if model.R_diagonal is None else K * model.R_diagonal
    # P = (I - K H) P (I - K H)^T + K R K^T   (Joseph form, as filterpy)
    P_post = I_KH @ P @ I_KH.transpose(0, 2, 1) + KR @ K.transpose(0, 2, 1)
    return x_post, P_post


def _inverse_2x2(S: FloatArray) -> FloatArray:
    """S^-1 of each 2x2 [[a, b], [b', c]]: [[c, -b], [-b', a]] / (a c - b b')."""
    det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
    # the reversed transpose [[c, b], [b', a]], signs flipped off the diagonal
    inverse: FloatArray = S[:, ::-1, ::-1].transpose(0, 2, 1) * _COFACTOR_SIGN / det[:, None, None]
    return inverse


def _kalman_update_any_h(
    x: FloatArray, P: FloatArray, z: FloatArray, model: MotionModel
) -> tuple[FloatArray, FloatArray]:
    """:func:`kalman_update` for a measurement matrix H that is not [I 0]."""
    H, R = model.H, model.R
    # y = z - H x
    y = z - x @ H.T
    # S = H P H^T + R
    PHT = P @ H.T
    S = H @ PHT + R
    # K = P H^T S^-1
    K = PHT @ _inverse_2x2(S)
    # x = x + K y
    x_post = x + (K @ y[:, :, None])[:, :, 0]
    # P = (I - K H) P (I - K H)^T + K R K^T   (Joseph form, as filterpy)
    I_KH = np.eye(model.dim) - K @ H
    P_post = I_KH @ P @ I_KH.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
    return x_post, P_post


def update_tracks(
    tracks: TrackSet,
    detections: Detections,
    association: Association,
    model: MotionModel,
    management: TrackManagement,
) -> TrackSet:
    """Posterior tracks: assigned ones updated, all with a hit or a miss recorded."""
    n = len(tracks)
    if n == 0:
        return tracks
    rows, cols = association.track_index, association.detection_index
    window_mask = (1 << management.confirm_window) - 1
    if model.measures_position and compiled():
        return _update_loops(tracks, detections, association, model, window_mask,
                             management.confirm_hits)
    if rows.size == 0:  # no track got a detection: only the misses
        x, P, z, hits, radius = tracks.x, tracks.P, tracks.z, tracks.hits, tracks.radius
        history = (tracks.history << 1) & window_mask
        misses = tracks.misses + 1
    else:
        hit = np.zeros(n, dtype=np.bool_)
        hit[rows] = True
        # the raw input of a planner that bypasses the filter (PlannerConfig.track_input)
        z = tracks.z.copy()
        z[rows] = detections.positions[cols]
        # every track is updated (a track without a detection on its last one, which is
        # as cheap as picking the rows out) and the assigned ones keep theirs
        x, P = kalman_update(tracks.x, tracks.P, z, model)
        if rows.size < n:
            x = np.where(hit[:, None], x, tracks.x)
            P = np.where(hit[:, None, None], P, tracks.P)
        hits = tracks.hits + hit
        # running mean of the measured radius (a track without a detection adds 0)
        measured = tracks.radius.copy()
        measured[rows] = detections.radii[cols]
        radius = tracks.radius + (measured - tracks.radius) / hits
        # shift the hit history by one frame; keep the last N frames
        history = ((tracks.history << 1) | hit) & window_mask
        misses = np.where(hit, 0, tracks.misses + 1)
    confirmed = tracks.confirmed | (management.window_hits(history) >= management.confirm_hits)
    return TrackSet(tracks.ids, x, P, radius, hits, history, misses, tracks.age + 1, confirmed,
                    z)


def _update_loops(tracks: TrackSet, detections: Detections, association: Association,
                  model: MotionModel, window_mask: int, confirm_hits: int) -> TrackSet:
    """:func:`update_tracks` through the compiled loop."""
    rows, cols = association.track_index, association.detection_index
    x, P, z, radius, hits, history, misses, age, confirmed = update_kernel(
        tracks.x, tracks.P, tracks.z, tracks.radius, tracks.hits, tracks.history,
        tracks.misses, tracks.age, tracks.confirmed, rows,
        detections.positions[cols], detections.radii[cols], model.R,
        model.R_diagonal is not None, window_mask, confirm_hits)
    return TrackSet(tracks.ids, x, P, radius, hits, history, misses, age, confirmed, z)
