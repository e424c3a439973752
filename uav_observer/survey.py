"""The drone's survey: its occupancy map of static terrain and the obstacles' density.

``Surveyor.update(uav, tracks, tick, t)`` runs once per world frame beside the tracker.
On each sensor frame (:func:`~uav_observer.sensor.sensor_fires`) the cells whose centre
lies in the footprint are classified by the terrain detector of :mod:`mapping` (hits,
misses and false reports drawn from ``default_rng([seed, MAP_STREAM])``), and the frame's
confirmed tracks inside the footprint are counted over the free area it covered: the
cells seen there and believed free (the drone does not know the truth, so it cannot
use the true free area). The density (:mod:`density`) is over the last
``mapping.density_window`` seconds of sensor frames, and its error counts the share of
the map's (believed) free area the footprint covers.

The true terrain enters only as :func:`true_cells`, what a perfect detector would
report: the detector model then adds its errors, exactly as the sensor model reads the
true obstacles to simulate detections.

The map is published on a fixed beat, every ``mapping.publish_every`` seconds from t = 0
(:func:`protocol.maps.map_beat`), whether or not it changed, so a receiver in lockstep
knows at which frames to wait for one; ``version`` grows only when the believed map
(occupied and known bits) differs from the last one, and a receiver replans only on a
new version. A cell is published once ``mapping.min_looks`` frames have seen it, as
occupied once its log-odds exceed ``mapping.occupied_log_odds``, and it stays occupied
until a beat finds them at 0 or below, where the belief no longer favours occupied
(hysteresis): with the threshold alone, two misses in a row took a saturated cell
(``clamp``, :func:`~uav_observer.mapping.observe_cells`) below it, and the map showed a
cell it still believed occupied as free; the footprint, gone on, never looked again, and
the robot drove into the corner of a box in that cell. A free cell must still pass the
threshold to be mapped occupied, so a short run of false reports stays free. The
density goes out on the same beat; before it is finite (fewer than two frames with free
area) its ``value`` and ``error`` are -1 (the codec refuses NaN).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import shapely

from protocol.maps import MAP_STREAM, DensityEstimate, OccupancyMap, map_beat, pack_cells
from protocol.messages import TrackList, TrackStatus, VehicleState
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap, item_geometry
from uav_observer.density import estimate_density
from uav_observer.mapping import BoolArray, GridGeometry, OccupancyBelief, observe_cells
from uav_observer.sensor import sensor_fires
from uav_observer.sensors import make_sensor

__all__ = ["SurveyOutput", "Surveyor", "map_geometry", "true_cells"]


def map_geometry(scenario: Scenario) -> GridGeometry:
    """The grid over the whole map at ``mapping.resolution`` (cells may overhang the far
    borders by less than a cell)."""
    r = scenario.mapping.resolution
    shape = (max(1, math.ceil(scenario.map.width / r - 1e-9)),
             max(1, math.ceil(scenario.map.height / r - 1e-9)))
    return GridGeometry((0.0, 0.0), r, shape)


def true_cells(terrain: TerrainMap, geometry: GridGeometry) -> BoolArray:
    """Cells whose centre lies in a terrain item (within its inflation radius)."""
    centres = geometry.centres()
    inside = np.zeros(len(centres), dtype=bool)
    for item in terrain.items:
        core, radius = item_geometry(item)
        region = core.buffer(radius, quad_segs=32) if radius > 0.0 else core
        # only the centres in the region's box can be in it: the others stay False
        x0, y0, x1, y1 = region.bounds
        box = np.flatnonzero((centres[:, 0] >= x0) & (centres[:, 0] <= x1)
                             & (centres[:, 1] >= y0) & (centres[:, 1] <= y1))
        inside[box] |= np.asarray(shapely.contains_xy(region, centres[box, 0],
                                                      centres[box, 1]), dtype=bool)
    return inside.reshape(geometry.shape)


@dataclass(frozen=True, slots=True)
class SurveyOutput:
    """What one frame publishes: the map and the density on a beat, None otherwise."""

    map: OccupancyMap | None = None
    density: DensityEstimate | None = None


class Surveyor:
    """The survey's state across frames (module docstring)."""

    def __init__(self, scenario: Scenario, terrain: TerrainMap) -> None:
        self._scenario = scenario
        self._geometry = map_geometry(scenario)
        self._truth = true_cells(terrain, self._geometry)
        self._centres = self._geometry.centres()
        self._rng = np.random.default_rng([scenario.seed, MAP_STREAM])
        self._sensor = make_sensor(scenario.sensor)
        self._belief = OccupancyBelief.unknown(self._geometry)
        frames = max(1, round(scenario.mapping.density_window * scenario.sensor.rate))
        self._window: deque[tuple[int, float]] = deque(maxlen=frames)
        self._published: OccupancyMap | None = None
        self._occupied = np.zeros(self._geometry.shape, dtype=bool)
        """The cells the last published map showed occupied (the hysteresis's state)."""
        self._last_density: DensityEstimate | None = None

    @property
    def belief(self) -> OccupancyBelief:
        return self._belief

    @property
    def truth(self) -> BoolArray:
        """The true occupancy of each cell (for the map's quality metrics only)."""
        return self._truth

    @property
    def last_density(self) -> DensityEstimate | None:
        """The density estimate last published (None before the first)."""
        return self._last_density

    def update(self, uav: VehicleState | None, tracks: TrackList, tick: int, t: float
               ) -> SurveyOutput:
        """One world frame: maybe sense the terrain and count tracks, maybe publish.
        ``uav`` is the pose the observer holds, None before any has arrived (nothing is
        sensed: the frame cannot be placed)."""
        s = self._scenario
        if uav is not None and sensor_fires(tick, s.map.dt, s.sensor.rate):
            self._sense(uav, tracks)
        if not map_beat(tick, s.map.dt, s.mapping.publish_every):
            return SurveyOutput()
        density = self._density(tick, t)
        if density.value >= 0.0:
            self._last_density = density
        return SurveyOutput(self._new_version(tick, t), density)

    def _sense(self, uav: VehicleState, tracks: TrackList) -> None:
        m = self._scenario.mapping
        footprint = self._sensor.footprint(uav)
        seen = footprint.contains(self._centres).reshape(self._geometry.shape)
        self._belief = observe_cells(self._belief, seen, self._truth, m.hit_probability,
                                     m.false_probability, self._rng)
        confirmed = [(k.x, k.y) for k in tracks.tracks if k.status == TrackStatus.CONFIRMED]
        inside = footprint.contains(np.asarray(confirmed, dtype=np.float64).reshape(-1, 2))
        free = seen & ~self._belief.occupied()
        self._window.append((int(inside.sum()), float(free.sum()) * m.resolution**2))

    def published_cells(self) -> tuple[BoolArray, BoolArray]:
        """The cells the map publishes as (occupied, known): known when seen at least
        ``mapping.min_looks`` times, occupied when known and their log-odds exceed
        ``mapping.occupied_log_odds``, or exceed 0 in a cell the last map published
        occupied (the module docstring's hysteresis)."""
        m = self._scenario.mapping
        known = self._belief.looks >= m.min_looks
        log_odds = self._belief.log_odds
        held = self._occupied & (log_odds > 0.0)
        return ((log_odds > m.occupied_log_odds) | held) & known, known

    def _new_version(self, tick: int, t: float) -> OccupancyMap:
        cells = self.published_cells()
        self._occupied = cells[0]
        occupied, known = pack_cells(cells[0]), pack_cells(cells[1])
        last = self._published
        same = last is not None and last.occupied == occupied and last.known == known
        version = 1 if last is None else last.version + (0 if same else 1)
        g = self._geometry
        self._published = OccupancyMap(
            tick=tick, t=t, stamp_ns=0, version=version, resolution=g.resolution,
            origin=g.origin, shape=g.shape, occupied=occupied, known=known)
        return self._published

    def _density(self, tick: int, t: float) -> DensityEstimate:
        counts = [c for c, _ in self._window]
        areas = [a for _, a in self._window]
        # the map's free area as the drone believes it (cells it has not seen count free)
        free = float((~self._belief.occupied()).sum()) * self._scenario.mapping.resolution**2
        d = estimate_density(counts, areas, max(1, round(self._scenario.sensor.rate)), free)
        known = math.isfinite(d.value) and math.isfinite(d.error)
        return DensityEstimate(tick=tick, t=t, stamp_ns=0, value=d.value if known else -1.0,
                               error=d.error if known else -1.0, frames=d.frames)
