"""Stage 4, initiate: a tentative track for every detection no track took.

One-point initiation: the position is the detection (variance R), the velocity (and the
acceleration, CA model) zero with a variance from the obstacles' limits: per axis
``sigma_v = V / sqrt(2)`` and ``sigma_a = A / sqrt(2)``, the per-axis RMS of a body moving
at the limit V (accelerating at A) in a random direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from uav_observer.kalman import MotionModel
from uav_observer.sensor import Detections
from uav_observer.tracks import TrackSet

__all__ = ["Initiator", "OnePointInitiator"]


class Initiator(Protocol):
    """What the tracker calls for stage 4: new tracks with ids from ``first_id`` upwards."""

    def __call__(self, detections: Detections, model: MotionModel, first_id: int) -> TrackSet: ...


@dataclass(frozen=True, slots=True)
class OnePointInitiator:
    """Tentative tracks at the detections, at rest, with a wide velocity prior."""

    max_speed: float = 2.0
    """V (m/s), Eq. (3)."""
    max_acceleration: float = 2.0
    """A (m/s²), Eq. (4): the acceleration prior of the CA model."""
    confirm_hits: int = 3
    """M: a new track is confirmed at once when M = 1."""

    def prior_covariance(self, model: MotionModel) -> NDArray[np.float64]:
        """P0 (d, d): R on the position, then the velocity (and acceleration) variances."""
        d = model.dim
        P0 = np.zeros((d, d))
        P0[:2, :2] = model.R
        P0[2, 2] = P0[3, 3] = (self.max_speed / math.sqrt(2.0)) ** 2
        if d == 6:
            P0[4, 4] = P0[5, 5] = (self.max_acceleration / math.sqrt(2.0)) ** 2
        return P0

    def __call__(self, detections: Detections, model: MotionModel, first_id: int) -> TrackSet:
        n = len(detections)
        if n == 0:
            return TrackSet.empty(model.dim)
        x = np.zeros((n, model.dim))
        x[:, :2] = detections.positions
        P = np.repeat(self.prior_covariance(model)[None], n, axis=0)
        # one hit, a history of one hit, one frame old: one read-only array for the three
        ones = np.ones(n, dtype=np.int64)
        return TrackSet(
            ids=np.arange(first_id, first_id + n, dtype=np.int64), x=x, P=P,
            radius=detections.radii.copy(), hits=ones, history=ones,
            misses=np.zeros(n, dtype=np.int64), age=ones,
            confirmed=(np.ones if self.confirm_hits <= 1 else np.zeros)(n, dtype=np.bool_),
        )
