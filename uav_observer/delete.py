"""Stage 5, delete: drop the tracks that are lost or were never real.

- Any track with K consecutive misses (``tracker.delete_misses``).
- Any track whose position variance (largest eigenvalue of its 2x2 position covariance)
  exceeds ``tracker.max_position_variance``.
- A tentative track that can no longer collect M hits within its first N frames:
  ``hits in window + (N - age) < M`` (so at the latest when its age reaches N).
"""

from __future__ import annotations

import numpy as np

from uav_observer.kalman_kernel import compiled, delete_kernel
from uav_observer.tracks import BoolArray, TrackManagement, TrackSet

__all__ = ["TRACE_MARGIN", "delete_tracks"]

TRACE_MARGIN = 1.0 - 1e-9
"""How far below the variance bound a trace must be to skip the eigenvalues (rounding)."""


def delete_tracks(tracks: TrackSet, management: TrackManagement) -> TrackSet:
    """The tracks kept."""
    if len(tracks) == 0:
        return tracks
    if compiled():
        bound = management.max_position_variance
        doomed, reached = delete_kernel(
            tracks.P, tracks.misses, tracks.age, tracks.history, tracks.confirmed,
            management.delete_misses, management.confirm_window, management.confirm_hits,
            bound * TRACE_MARGIN)
        if reached:
            doomed |= tracks.position_variance() > bound
    else:
        doomed = _doomed_arrays(tracks, management)
    if not doomed.any():
        return tracks
    return tracks.select(~doomed)


def _doomed_arrays(tracks: TrackSet, management: TrackManagement) -> BoolArray:
    """The tracks to drop, in array form."""
    doomed = tracks.misses >= management.delete_misses
    # lambda_max <= trace: when every trace is clearly below the bound, none diverged
    P = tracks.P
    if not (P[:, 0, 0] + P[:, 1, 1]).max() < management.max_position_variance * TRACE_MARGIN:
        doomed |= tracks.position_variance() > management.max_position_variance
    frames_left = np.maximum(management.confirm_window - tracks.age, 0)
    doomed |= ~tracks.confirmed & (
        management.window_hits(tracks.history) + frames_left < management.confirm_hits
    )
    return doomed
