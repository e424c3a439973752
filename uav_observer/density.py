"""The environmental density of moving obstacles: confirmed tracks per free square metre.

The paper acquires "the environmental density ... during the initial global path
construction" and chooses the critical radius r_ca for it (Fig. 5 is success against
density for each r_ca). The drone estimates it from what it tracks: in each frame of a
window, the confirmed tracks inside its footprint over the free (non-terrain) area the
footprint covers. The estimate is the ratio of the window's sums (a ratio of means, so
frames that see more area weigh more). Its standard error has two parts:

- the frames' scatter, treating them as ``independent_every`` frames apart, because
  consecutive frames see the same obstacles;
- where the footprint sees only a share p of the map's free area (the 20 m maps: about
  half), the spread of how many of the map's obstacles happen to be in view. With the
  obstacles spread over the free area, the count in view is binomial, n p (1 - p), so
  the estimate of the map's density D = n / A_map varies by D (1 - p) / A_view; the
  window counts as one such draw, since walkers cross a footprint in about the window's
  length. On the paper's map the footprint sees it all (p = 1) and this part vanishes.
  Without this part the stated error said how noisy the count in the window is, not how
  far the footprint's density is from the map's (on the 20 m maps the estimate missed the
  map's density by up to six times the error it stated).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["Density", "estimate_density"]


@dataclass(frozen=True, slots=True)
class Density:
    """``value`` (obstacles per m²) with its standard error ``error``, from ``frames``."""

    value: float
    error: float
    frames: int


def estimate_density(counts: Sequence[int], free_areas: Sequence[float],
                     independent_every: int = 10, map_free_area: float = math.inf
                     ) -> Density:
    """Density over a window: ``counts[k]`` confirmed tracks in frame k's footprint,
    ``free_areas[k]`` its free area (m²); ``map_free_area`` (m²) the map's free area the
    estimate stands for (the sampling part of the error, module docstring; infinite
    leaves it out). NaN with no area seen."""
    if len(counts) != len(free_areas):
        raise ValueError(f"{len(counts)} counts for {len(free_areas)} areas")
    if independent_every < 1:
        raise ValueError(f"independent_every must be >= 1, got {independent_every}")
    area = math.fsum(free_areas)
    if area <= 0.0:
        return Density(math.nan, math.nan, len(counts))
    value = math.fsum(counts) / area
    per_frame = [c / a for c, a in zip(counts, free_areas, strict=True) if a > 0.0]
    samples = max(1, len(per_frame) // independent_every)
    if len(per_frame) < 2:
        return Density(value, math.nan, len(counts))
    mean = math.fsum(per_frame) / len(per_frame)
    variance = math.fsum((d - mean) ** 2 for d in per_frame) / (len(per_frame) - 1)
    view = area / len(per_frame)
    share = min(1.0, view / map_free_area) if map_free_area > 0.0 else 1.0
    # Var(D) = D (1 - p) / A_view: the binomial count in view, one draw per window
    sampling = value * (1.0 - share) / view
    return Density(value, math.sqrt(variance / samples + sampling), len(counts))
