"""Stage 5, delete: drop the tracks that are lost or were never real.

- Any track with K consecutive misses (``tracker.delete_misses``).
- Any track whose position variance (largest eigenvalue of its 2x2 position covariance)
  exceeds ``tracker.max_position_variance``.
- A tentative track that can no longer collect M hits within its first N frames:
  ``hits in window + (N - age) < M`` (so at the latest when its age reaches N).
"""

from __future__ import annotations

import numpy as np

from uav_observer.tracks import TrackManagement, TrackSet

__all__ = ["delete_tracks"]


def delete_tracks(tracks: TrackSet, management: TrackManagement) -> TrackSet:
    """The tracks kept."""
    if len(tracks) == 0:
        return tracks
    lost = tracks.misses >= management.delete_misses
    diverged = tracks.position_variance() > management.max_position_variance
    frames_left = np.maximum(management.confirm_window - tracks.age, 0)
    hopeless = ~tracks.confirmed & (
        management.window_hits(tracks.history) + frames_left < management.confirm_hits
    )
    keep = ~(lost | diverged | hopeless)
    if keep.all():
        return tracks
    return tracks.select(keep)
