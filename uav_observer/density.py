"""The environmental density of moving obstacles: confirmed tracks per free square metre.

The paper acquires "the environmental density ... during the initial global path
construction" and chooses the critical radius r_ca for it (Fig. 5 is success against
density for each r_ca). The drone estimates it from what it tracks: in each frame of a
window, the confirmed tracks inside its footprint over the free (non-terrain) area the
footprint covers. The estimate is the ratio of the window's sums (a ratio of means, so
frames that see more area weigh more); its standard error treats the frames as
``independent_every`` frames apart, because consecutive frames see the same obstacles.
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
                     independent_every: int = 10) -> Density:
    """Density over a window: ``counts[k]`` confirmed tracks in frame k's footprint,
    ``free_areas[k]`` its free area (m²). NaN with no area seen."""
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
    return Density(value, math.sqrt(variance / samples), len(counts))
