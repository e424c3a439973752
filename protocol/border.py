"""The map's border as the world applies it to obstacles: reflection (Sec. II-B).

An obstacle's centre stays in [lo, hi] = [r, size - r] on each axis; a free trajectory
that leaves the box is folded back into it like a billiard ball. world_sim moves the
obstacles with this fold, the tracker folds its priors with it (``tracker.mirror_at_border``)
and the sampling planner its predictions, so the three agree to the bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["fold"]


def fold(p: ArrayLike, lo: ArrayLike, hi: ArrayLike
         ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Free positions folded into [lo, hi] (all broadcast), and where the fold reversed the
    direction of motion (an odd number of reflections: velocity and acceleration flip).

    s = (p - lo) mod 2L with L = hi - lo; x = lo + s, or lo + 2L - s on a mirrored leg.
    """
    p, lo, hi = np.asarray(p, np.float64), np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    span = np.maximum(hi - lo, 1e-9)
    s = np.mod(p - lo, 2.0 * span)
    flipped = s > span
    folded: NDArray[np.float64] = lo + np.where(flipped, 2.0 * span - s, s)
    return folded, flipped
