"""Collisions between the robot and the obstacles (Sec. II-A: the bodies touch).

A collision is a centre distance below r_robot + r_obstacle. It is judged at the closest
approach within each frame, not only at frame instants: the relative motion between two
frames is interpolated linearly, d(s) = d0 + s (d1 - d0) for s in [0, 1], so an obstacle
that passes through the robot between frames is still caught.

Points of the plane are complex numbers x + iy here: it keeps the per-frame check to a
few cheap numpy operations over the obstacles (a sweep runs millions of frames).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["as_complex", "closest_approach", "separation"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

_TINY = 1e-300
"""Added to |e|² so that a still relative motion (e = 0, so d0·e = 0) gives s* = 0."""


def as_complex(points: ArrayLike) -> ComplexArray:
    """Points ``(..., 2)`` as complex numbers x + iy ``(...)``."""
    p = np.asarray(points, dtype=np.float64)
    out: ComplexArray = p[..., 0] + 1j * p[..., 1]
    return out


def closest_approach(
    robot0: complex, robot1: complex, obstacles0: ComplexArray, obstacles1: ComplexArray
) -> FloatArray:
    """Smallest centre distance (m) over one frame, per obstacle, ``(n,)``.

    ``robot0``/``robot1``: the robot centre at the frame's start and end;
    ``obstacles0``/``obstacles1``: the obstacle centres ``(n,)``; all as x + iy.
    """
    d0 = obstacles0 - robot0
    e = (obstacles1 - robot1) - d0
    # s* = clip(-d0·e / |e|², 0, 1), with d0·e = Re(d0 conj(e))
    s = -(d0 * e.conjugate()).real / ((e * e.conjugate()).real + _TINY)
    s = np.minimum(np.maximum(s, 0.0), 1.0)
    out: FloatArray = np.abs(d0 + s * e)
    return out


def separation(distance: FloatArray, robot_radius: float, obstacle_radius: float) -> FloatArray:
    """Gap between the bodies (m): centre distance minus both radii; < 0 means overlap."""
    out: FloatArray = distance - (robot_radius + obstacle_radius)
    return out
