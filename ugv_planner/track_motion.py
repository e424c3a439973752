"""Each track's acceleration, estimated from its own velocity history (not in the paper).

The world moves obstacles on chains of constant-acceleration segments (Sec. II-B), so a
constant-velocity prediction misses up to ``0.5 A τ²``: at A = 2 m/s² that is 0.9 m over
a 0.95 s look-ahead, more than a robot radius. The velocity a track carries is enough to
recover the acceleration: the least-squares slope of its last ``window`` velocities
against their sensor times. Two things keep the slope honest:

- **Bounces.** At a border the world mirrors the trajectory, flipping the normal velocity
  component (and the acceleration with it). A component that jumps to nearer its own
  negation than itself, by more than the acceleration limit allows, is a bounce: the
  stored history of that axis is negated, so the slope is the one of the mirrored (current)
  motion, not a spike.
- **Noise.** A tracker's velocities are noisy; the least-squares slope of samples at times
  t_j has a variance of ``σ_v² / Σ (t_j - t̄)²`` for independent errors. The estimate is
  shrunk towards zero by the Wiener gain ``A² / (A² + var)``, so ideal tracks (σ_v = 0)
  keep their exact slope and noisy ones count only as much as they can be trusted. The
  result is clipped to the limit ``A``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray

__all__ = ["AccelerationEstimator"]

FloatArray = NDArray[np.float64]


class AccelerationEstimator:
    """Per-track acceleration from the velocity history, updated once per sensor frame."""

    def __init__(self, max_acceleration: float, window: int = 4) -> None:
        if window < 2:
            raise ValueError(f"window: must be >= 2, got {window}")
        self._limit = max_acceleration
        self._window = window
        self._history: dict[int, deque[tuple[float, float, float]]] = {}
        self._frame = -np.inf

    def update(self, ids: NDArray[np.int64], t_sensor: float, v: FloatArray,
               sigma_v: FloatArray) -> FloatArray:
        """Accelerations ``(n, 2)`` for the tracks ``ids`` with velocities ``v`` ``(n, 2)``
        measured at ``t_sensor`` (s); a frame already seen is not stored twice."""
        fresh = t_sensor > self._frame
        if fresh:
            self._frame = t_sensor
            kept = {int(i) for i in ids}
            for gone in [k for k in self._history if k not in kept]:
                del self._history[gone]
        out: list[tuple[float, float]] = []
        for row, track in enumerate(ids.tolist()):
            history = self._history.setdefault(track, deque(maxlen=self._window))
            if fresh:
                self._add(history, t_sensor, float(v[row, 0]), float(v[row, 1]))
            out.append(self._slope(history, float(sigma_v[row])))
        return np.array(out, dtype=np.float64).reshape(-1, 2)

    def _add(self, history: deque[tuple[float, float, float]], t: float, vx: float,
             vy: float) -> None:
        if history:
            t0, vx0, vy0 = history[-1]
            allowed = 1.5 * self._limit * (t - t0)
            flip_x = abs(vx - vx0) > allowed and abs(vx + vx0) < abs(vx - vx0)
            flip_y = abs(vy - vy0) > allowed and abs(vy + vy0) < abs(vy - vy0)
            if flip_x or flip_y:
                sx, sy = (-1.0 if flip_x else 1.0), (-1.0 if flip_y else 1.0)
                mirrored = [(s, sx * a, sy * b) for s, a, b in history]
                history.clear()
                history.extend(mirrored)
        history.append((t, vx, vy))

    def _slope(self, history: deque[tuple[float, float, float]],
               sigma_v: float) -> tuple[float, float]:
        # least squares on a handful of samples: plain floats beat array set-up here
        m = len(history)
        if m < 2:
            return 0.0, 0.0
        t_sum = 0.0
        for h in history:
            t_sum += h[0]
        t_mean = t_sum / m
        spread = sx = sy = 0.0  # summed in the samples' order, one pass
        for t, vx, vy in history:
            dt = t - t_mean
            spread += dt ** 2
            sx += dt * vx
            sy += dt * vy
        if spread <= 0.0:
            return 0.0, 0.0
        ax, ay = sx / spread, sy / spread
        noise = sigma_v * sigma_v / spread
        limit2 = self._limit * self._limit
        gain = limit2 / (limit2 + noise)
        ax, ay = ax * gain, ay * gain
        norm = math.hypot(ax, ay)
        if norm > self._limit:
            ax, ay = ax * (self._limit / norm), ay * (self._limit / norm)
        return ax, ay
