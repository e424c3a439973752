"""The sensor model's detections of the obstacles in a disc footprint as one loop, in the
subset numba compiles (uav_observer/sensor.py runs it compiled, or takes its array form).

After the frame's draws, the array form tests each centre against the footprint, picks
the detected ones in view and adds their noise: about a dozen numpy calls on arrays of
ten elements, where each call's overhead is most of its cost. The loop makes the same
subtractions, products, sums, comparisons and floors per obstacle, in truth order, so the
two give the same bits (no product is summed through a BLAS here).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from protocol.compiled import lazy_loop

__all__ = ["disc_detections", "disc_detections_loops"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def disc_detections_loops(states: FloatArray, radii: FloatArray, ids: IntArray,
                          detected: BoolArray, position_noise: FloatArray,
                          radius_noise: FloatArray, cx: float, cy: float, r2: float
                          ) -> tuple[FloatArray, FloatArray, IntArray]:
    """Positions (k, 2), radii (k,) and ids (k,) of the detected obstacles whose centre
    (``states`` (n, >=2)) lies in the disc of centre (cx, cy) and squared radius ``r2``
    (``Disc.contains``), with their drawn noise added, the radii floored at 0
    (``np.maximum(r, 0.0)``: NaN stays, -0 becomes +0)."""
    n = states.shape[0]
    keep = np.empty(n, dtype=np.bool_)
    k = 0
    for i in range(n):
        dx = states[i, 0] - cx
        dy = states[i, 1] - cy
        keep[i] = detected[i] and dx * dx + dy * dy <= r2
        k += keep[i]
    positions = np.empty((k, 2))
    measured = np.empty(k)
    kept_ids = np.empty(k, dtype=np.int64)
    j = 0
    for i in range(n):
        if keep[i]:
            positions[j, 0] = states[i, 0] + position_noise[i, 0]
            positions[j, 1] = states[i, 1] + position_noise[i, 1]
            r = radii[i] + radius_noise[i]
            measured[j] = r if (r > 0.0 or r != r) else 0.0
            kept_ids[j] = ids[i]
            j += 1
    return positions, measured, kept_ids


disc_detections = lazy_loop(disc_detections_loops)
"""``disc_detections()``: the loop compiled (and True), or the plain function (and False)
without numba."""
