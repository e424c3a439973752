"""The drone's map of static terrain: a log-odds occupancy grid built from its footprint.

The paper builds "an initial global map ... with the help of other robots, such as UAVs"
before the UGV plans its global path. The drone does not copy the truth: in every sensor
frame each grid cell whose centre lies in the footprint is classified by a detector that
reports an occupied cell with probability ``p_hit`` and a free cell as occupied with
probability ``p_false``, and the report enters the cell's log-odds (the standard binary
Bayes filter, Thrun et al., *Probabilistic Robotics*, Table 9.1, with a zero prior):

    l_k = l_{k-1} + log(p_hit / p_false)              if the cell was reported occupied
    l_k = l_{k-1} + log((1 - p_hit) / (1 - p_false))  otherwise

clamped to ``[-clamp, clamp]`` so a moving obstacle parked on a cell for a while cannot
freeze it. Cells never seen stay at 0 (unknown). The randomness is the generator passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["GridGeometry", "MapQuality", "OccupancyBelief", "map_quality", "observe_cells"]

BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GridGeometry:
    """Where the grid lies: ``origin`` is the (x, y) corner of cell [0, 0] (m), cells are
    ``resolution`` m squares, ``shape`` is (rows along x, columns along y)."""

    origin: tuple[float, float]
    resolution: float
    shape: tuple[int, int]

    def centres(self) -> FloatArray:
        """Cell centres, shape ``(rows * cols, 2)``, row-major."""
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        x = self.origin[0] + (ix.ravel() + 0.5) * self.resolution
        y = self.origin[1] + (iy.ravel() + 0.5) * self.resolution
        return np.column_stack([x, y])


@dataclass(frozen=True, slots=True)
class OccupancyBelief:
    """Log-odds of occupancy per cell (0 = unknown) and how often each cell was seen."""

    geometry: GridGeometry
    log_odds: FloatArray
    looks: NDArray[np.int64]

    @classmethod
    def unknown(cls, geometry: GridGeometry) -> OccupancyBelief:
        return cls(geometry, np.zeros(geometry.shape), np.zeros(geometry.shape, np.int64))

    def occupied(self) -> BoolArray:
        """Cells believed occupied (log-odds > 0)."""
        return self.log_odds > 0.0

    def known(self) -> BoolArray:
        return self.looks > 0


def observe_cells(belief: OccupancyBelief, seen: BoolArray, truth: BoolArray,
                  p_hit: float, p_false: float, rng: np.random.Generator,
                  clamp: float = 6.0) -> OccupancyBelief:
    """One sensor frame over the cells ``seen`` (inside the footprint), against the true
    occupancy ``truth`` (same shape). One uniform draw per grid cell, in order, seen or
    not, so the draws of one cell do not depend on where the footprint lies."""
    if not (0.0 < p_false < p_hit < 1.0):
        raise ValueError(f"need 0 < p_false < p_hit < 1, got p_false={p_false}, "
                         f"p_hit={p_hit}")
    u = rng.random(belief.geometry.shape)
    # a report of "occupied": with p_hit on occupied cells, with p_false on free ones
    reported = u < np.where(truth, p_hit, p_false)
    hit, miss = math.log(p_hit / p_false), math.log((1.0 - p_hit) / (1.0 - p_false))
    step = np.where(reported, hit, miss) * seen
    log_odds = np.clip(belief.log_odds + step, -clamp, clamp)
    return OccupancyBelief(belief.geometry, log_odds, belief.looks + seen)


@dataclass(frozen=True, slots=True)
class MapQuality:
    """``coverage``: share of cells seen at least once; ``agreement``: share of the seen
    cells whose belief (occupied or free) matches the truth."""

    coverage: float
    agreement: float


def map_quality(belief: OccupancyBelief, truth: BoolArray) -> MapQuality:
    known = belief.known()
    if not known.any():
        return MapQuality(0.0, math.nan)
    agree = belief.occupied()[known] == truth[known]
    return MapQuality(float(known.mean()), float(agree.mean()))
