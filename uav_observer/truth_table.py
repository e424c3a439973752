"""The truth of one frame as arrays, built once for the frame's readers.

The sensor model and the tracking metrics both read the frame's obstacles as arrays;
building them from the tuple of :class:`~protocol.messages.ObstacleTruth` is a few
microseconds each time, a visible part of an in-process frame at 10 obstacles. So the
arrays of the last tuple asked for are kept, keyed on the tuple itself (held, so its
identity cannot be reused while the entry lives): a frame's second reader gets the first
one's arrays. The arrays are shared, so they are read-only: a reader that wrote into them
would change what the frame's other readers see (numpy raises instead).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from protocol.messages import ObstacleTruth
from uav_observer.tracks import set_writeable

__all__ = ["TruthTable", "truth_table"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


TruthTable = tuple[FloatArray, FloatArray, IntArray]
"""One frame's obstacles in truth order: rows (x, y, vx, vy) (n, 4), radii (n,) (m) (views
of one (n, 5) table) and ids (n,)."""

_EMPTY: TruthTable = (np.empty((0, 4)), np.empty(0), np.empty(0, dtype=np.int64))
for _array in _EMPTY:
    set_writeable(_array, False)
_last: tuple[Sequence[ObstacleTruth], TruthTable] | None = None


def truth_table(obstacles: Sequence[ObstacleTruth]) -> TruthTable:
    """The arrays of ``obstacles``; the same arrays for the same tuple asked again."""
    global _last
    last = _last  # one read: another thread may replace the entry meanwhile
    if last is not None and last[0] is obstacles:
        return last[1]
    if not obstacles:
        return _EMPTY
    table = np.array([(o.x, o.y, o.vx, o.vy, o.radius) for o in obstacles], dtype=np.float64)
    ids = np.array([o.id for o in obstacles], dtype=np.int64)
    set_writeable(table, False)  # and so its views
    set_writeable(ids, False)
    found = (table[:, :4], table[:, 4], ids)
    if type(obstacles) is tuple:  # a list could change under the key
        _last = (obstacles, found)
    return found
