"""The drone's map and density on the wire: ``uav/map`` and ``uav/density``.

The paper builds "an initial global map ... with the help of other robots, such as UAVs"
and acquires "the environmental density ... during the initial global path
construction" (Introduction, Conclusion). The observer publishes both:

- :class:`OccupancyMap`: a grid of ``shape`` (rows along x, columns along y) cells of
  ``resolution`` m from ``origin``; ``occupied`` and ``known`` are the cells' two bits,
  bit-packed row-major (``numpy.packbits``, big bit order), so a 20 x 20 m map at 0.25 m
  is 1,600 bytes whatever it shows. ``version`` counts the maps that differed from the
  one before; a receiver replans only on a new version.
- :class:`DensityEstimate`: confirmed tracks per free m² over the observer's window,
  its standard error and the number of frames behind it; ``value`` and ``error`` are -1
  while there is no estimate yet (the codec refuses NaN).

:class:`MappingConfig` is the scenario's ``[mapping]`` table: the drone's detector of
static terrain and how often the map is published. Mapping runs when ``uav.mode =
"survey"`` or ``mapping.enabled`` (:func:`mapping_on`); every other scenario runs as it
did before maps existed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAP_STREAM", "DensityEstimate", "MappingConfig", "OccupancyMap", "map_beat",
           "mapping_on",
           "pack_cells",
           "unpack_cells"]

MAP_STREAM = 7
"""The terrain detector's generator is ``default_rng([seed, MAP_STREAM])``: apart from the
sensor's stream, so mapping does not move a detection's draws."""


@dataclass(frozen=True, slots=True)
class MappingConfig:
    """``[mapping]``: the drone's terrain detector (uav_observer/survey.py)."""

    enabled: bool = False
    """Map and estimate the density without surveying (the drone where ``uav.mode`` puts
    it); survey mode maps whatever this says."""

    resolution: float = 0.25
    """Grid cell (m)."""
    hit_probability: float = 0.9
    """Chance a frame reports an occupied cell in the footprint as occupied."""
    false_probability: float = 0.05
    """Chance a frame reports a free cell in the footprint as occupied."""
    min_looks: int = 5
    """A cell enters the published map (known, and occupied if so believed) after this
    many frames have seen it: one look's false report would otherwise be terrain."""
    occupied_log_odds: float = 3.0
    """A known cell is published as occupied when its log-odds exceed this (3: about 95 %
    belief): a free cell's run of two or three false reports stays free. Once published
    occupied it stays so while its log-odds exceed 0 (uav_observer/survey.py)."""
    publish_every: float = 1.0
    """Period (s) at which the map is compared with the last published one and, if it
    differs, published as a new version."""
    density_window: float = 10.0
    """Length (s) of the window of sensor frames the density is estimated over."""


@dataclass(frozen=True, slots=True)
class OccupancyMap:
    """The drone's occupancy grid (module docstring); ``cells_*`` are packed bits."""

    tick: int
    t: float
    stamp_ns: int
    version: int
    resolution: float
    """(m)"""
    origin: tuple[float, ...]
    """(x, y) of the corner of cell [0, 0] (m)."""
    shape: tuple[int, ...]
    """(rows along x, columns along y)."""
    occupied: bytes
    known: bytes
    schema_version: int = 1


@dataclass(frozen=True, slots=True)
class DensityEstimate:
    """Moving obstacles per free m² (``value``, 1/m²) with its standard error (-1 and -1:
    no estimate yet)."""

    tick: int
    t: float
    stamp_ns: int
    value: float
    error: float
    frames: int
    schema_version: int = 1


def map_beat(tick: int, dt: float, publish_every: float) -> bool:
    """Whether frame ``tick`` (of ``dt`` s) publishes the map and the density: frame 0 and
    the first frame at or after each further multiple of ``publish_every`` (s). Both the
    observer and a lockstep planner compute it, so the planner knows when to wait."""
    if tick <= 0:
        return tick == 0
    # beats elapsed by time tick*dt, and by the frame before (1e-9: float slack)
    now = math.floor(tick * dt / publish_every + 1e-9)
    return now > math.floor((tick - 1) * dt / publish_every + 1e-9)


def mapping_on(uav_mode: str, enabled: bool) -> bool:
    """Whether the observer maps and estimates the density: in survey mode, or when asked."""
    return uav_mode == "survey" or enabled


def pack_cells(cells: NDArray[np.bool_]) -> bytes:
    """Row-major bits of a boolean grid."""
    return np.packbits(np.asarray(cells, dtype=bool).ravel()).tobytes()


def unpack_cells(data: bytes, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """The boolean grid of ``shape`` packed by :func:`pack_cells`; ``ValueError`` if the
    byte count does not fit the shape."""
    count = shape[0] * shape[1] if len(shape) == 2 else -1
    if count < 0 or len(data) != (count + 7) // 8:
        raise ValueError(f"{len(data)} bytes cannot hold a grid of shape {shape}")
    bits = np.unpackbits(np.frombuffer(data, dtype=np.uint8), count=count)
    return bits.astype(bool).reshape(shape)
