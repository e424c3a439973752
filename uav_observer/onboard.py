"""The UGV's own range sensor: range-bearing detections [r, φ] within r_sensing^max.

The paper names two sources of detections, "UAVs or onboard sensors such as LIDAR or
cameras", the onboard ones with a maximum range r_sensing^max and a circular sensing
region. This module is that second source, as a pure sensor model plus the same tracker
the drone runs (:class:`OnboardObserver`); :mod:`uav_observer.fusion` joins its tracks
with the drone's.

Visibility of obstacle i from the UGV at u with heading ψ (``onboard`` table):

- range: ``|p_i - u| <= max_range`` (the centre inside r_sensing^max);
- field of view: ``|wrap(atan2(p_i - u) - ψ)| <= field_of_view / 2`` (all round at 2π);
- line of sight (``occlusion``): the segment u -> p_i crosses no other obstacle's body
  nearer than p_i, and no static terrain item (its inflated geometry, shapely).

A visible obstacle is detected with probability p_d; the detection is the true range and
bearing (relative to ψ) plus N(0, σ_r²) and N(0, σ_φ²), placed in the map frame from the
UGV's pose. As in :mod:`uav_observer.sensor`, every draw is made for every obstacle in
truth order, in view or not, from the stream ``default_rng([seed, ONBOARD_STREAM])``: the
onboard sensor never moves the world's or the drone's random numbers. The onboard sensor
reports no clutter.

The tracker's measurement noise is isotropic, so the polar noise enters it as
``σ = max(σ_r, r_max σ_φ)``: the larger axis of the error ellipse at the far edge.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from shapely import LineString, prepared
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from protocol.codec import builder
from protocol.links import Feed, message_size
from protocol.messages import ObstacleTruth, Track, TrackList, TrackStatus, VehicleState
from protocol.scenario import OnboardConfig, Scenario
from protocol.terrain import TerrainMap, item_geometry
from uav_observer.footprint import Disc
from uav_observer.lidar import sense_lidar
from uav_observer.observer import ObserverState, advance
from uav_observer.sensor import Detections, SensorFrame, obstacle_arrays, sensor_fires
from uav_observer.tracker import Tracker

__all__ = [
    "ONBOARD_STREAM",
    "OnboardObserver",
    "UgvPerception",
    "line_of_sight",
    "onboard_visible",
    "polar_to_map",
    "sense_onboard",
    "terrain_blockers",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

ONBOARD_STREAM = 4
"""The onboard sensor's random stream: ``default_rng([scenario.seed, ONBOARD_STREAM])``."""

if TYPE_CHECKING:
    Blockers = prepared.PreparedGeometry[BaseGeometry]
    """The terrain's union, prepared for many ray tests."""

_ZERO_COVARIANCE = (0.0,) * 16
_track = builder(Track)


def terrain_blockers(terrain: TerrainMap | None) -> Blockers | None:
    """The union of the static items' inflated bodies (what a beam cannot pass), or None."""
    if terrain is None or not terrain.items:
        return None
    bodies: list[BaseGeometry] = []
    for item in terrain.items:
        core, radius = item_geometry(item)
        bodies.append(core.buffer(radius) if radius > 0 else core)
    return prepared.prep(unary_union(bodies))


def line_of_sight(states: FloatArray, radii: FloatArray, u: tuple[float, float],
                  blockers: Blockers | None) -> BoolArray:
    """Whether each obstacle's centre is seen from ``u`` past the others and the terrain.

    Obstacle j hides i when j's body reaches the segment u -> p_i before p_i:
    ``dist(p_j, segment) < r_j`` with p_j's projection strictly inside the segment.
    """
    p = states[:, :2] - np.asarray(u)
    n = p.shape[0]
    if n == 0:
        return np.zeros(0, dtype=bool)
    length2 = np.maximum(np.einsum("ij,ij->i", p, p), 1e-18)
    # s[i, j] = projection of p_j on the ray to p_i, as a fraction of |p_i|
    s = (p @ p.T).T / length2[:, None]
    closest = s[:, :, None] * p[:, None, :]
    gap2 = np.sum((p[None, :, :] - closest) ** 2, axis=2)
    hides = (gap2 < radii[None, :] ** 2) & (s > 0.0) & (s < 1.0)
    np.fill_diagonal(hides, False)
    clear: BoolArray = ~hides.any(axis=1)
    if blockers is not None:
        for i in np.flatnonzero(clear):
            ray = LineString([u, tuple(states[i, :2])])
            clear[i] = not blockers.intersects(ray)
    return clear


def onboard_visible(obstacles: tuple[ObstacleTruth, ...], ugv: VehicleState,
                    config: OnboardConfig,
                    blockers: Blockers | None = None) -> BoolArray:
    """Range, field-of-view and (``config.occlusion``) line-of-sight test, per obstacle."""
    states, radii = obstacle_arrays(obstacles)
    d = states[:, :2] - (ugv.x, ugv.y)
    in_range = np.hypot(d[:, 0], d[:, 1]) <= config.max_range
    if config.field_of_view < 2.0 * math.pi:
        off = np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - ugv.yaw)))
        in_range &= np.abs(off) <= config.field_of_view / 2.0
    if config.occlusion and in_range.any():
        in_range &= line_of_sight(states, radii, (ugv.x, ugv.y), blockers)
    return in_range


def polar_to_map(r: FloatArray, phi: FloatArray, ugv: VehicleState) -> FloatArray:
    """Detections [r, φ] (φ from the heading, towards east) as map points (n, 2)."""
    heading = ugv.yaw + phi
    return np.column_stack((ugv.x + r * np.cos(heading), ugv.y + r * np.sin(heading)))


def sense_onboard(obstacles: tuple[ObstacleTruth, ...], ugv: VehicleState,
                  config: OnboardConfig, rng: np.random.Generator,
                  blockers: Blockers | None = None) -> Detections:
    """One onboard frame: the detected obstacles' noisy [r, φ], placed in the map frame."""
    states, radii = obstacle_arrays(obstacles)
    n = len(obstacles)
    # draws for every obstacle, in truth order: detect?, range noise, bearing noise
    detected = rng.random(n) < config.detection_probability
    range_noise = rng.normal(0.0, 1.0, n) * config.range_noise
    bearing_noise = rng.normal(0.0, 1.0, n) * config.bearing_noise
    keep = detected & onboard_visible(obstacles, ugv, config, blockers)
    d = states[keep, :2] - (ugv.x, ugv.y)
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]) + range_noise[keep], 0.0)
    phi = np.arctan2(d[:, 1], d[:, 0]) - ugv.yaw + bearing_noise[keep]
    ids = np.array([o.id for o in obstacles], dtype=np.int64)[keep]
    return Detections(polar_to_map(r, phi, ugv), radii[keep], ids)


def _onboard_tracker(scenario: Scenario) -> Tracker:
    """The onboard tracker (``onboard.tracker``) with the onboard sensor's noise (module
    docstring)."""
    c = scenario.onboard
    sigma = max(c.range_noise, c.max_range * c.bearing_noise)
    sensor = dataclasses.replace(scenario.sensor, position_noise=sigma)
    return Tracker.from_scenario(dataclasses.replace(scenario, sensor=sensor,
                                                     tracker=c.tracker))


@dataclass(frozen=True, slots=True, eq=False)
class _Config:
    scenario: Scenario
    blockers: Blockers | None


class OnboardObserver:
    """The onboard sensor feeding the tracker, with the onboard rate and latency.

    ``update(obstacles, ugv, tick, t)`` has the drone observer's timing
    (:class:`uav_observer.observer.TrackerObserver`): frames wait ``onboard.latency`` in
    a FIFO; the list's ``source_t`` is the newest frame the tracker has seen. With
    ``onboard.perception = "ideal"`` the visible truth is the track list, fresh.
    """

    def __init__(self, scenario: Scenario, terrain: TerrainMap | None = None) -> None:
        # a lidar's beams stop at the terrain whatever ``occlusion`` says
        blocked = scenario.onboard.occlusion or scenario.onboard.model == "lidar"
        self._config = _Config(scenario, terrain_blockers(terrain) if blocked else None)
        self._tracker = _onboard_tracker(scenario)
        self._rng = np.random.default_rng([scenario.seed, ONBOARD_STREAM])
        self._state = ObserverState(self._tracker.initial_state())

    def update(self, obstacles: tuple[ObstacleTruth, ...], ugv: VehicleState, tick: int,
               t: float) -> TrackList:
        """One world frame: maybe sense, feed the frames whose latency has passed, publish."""
        s, blockers = self._config.scenario, self._config.blockers
        c = s.onboard
        if c.perception == "ideal":  # every visible centre, whichever the model
            return self._ideal(obstacles, ugv, tick, t)
        pending = self._state.pending
        if sensor_fires(tick, s.map.dt, c.rate):
            sense = sense_lidar if c.model == "lidar" else sense_onboard
            detections = sense(obstacles, ugv, c, self._rng, blockers)
            frame = SensorFrame(tick, t, detections, Disc(ugv.x, ugv.y, c.max_range))
            pending = (*pending, frame)
        tentative = c.tracker.publish_tentative or (c.fuse_tentative
                                                    and c.platforms == "fused")
        self._state = advance(self._state, self._tracker, pending, t, c.latency, tentative)
        last = self._state.last_frame
        return TrackList(tick=tick, t=t, stamp_ns=0, tracks=self._state.tracks,
                         source_tick=self._state.source_tick,
                         source_t=0.0 if last is None else last.t, blind=last is None)

    def _ideal(self, obstacles: tuple[ObstacleTruth, ...], ugv: VehicleState, tick: int,
               t: float) -> TrackList:
        seen = onboard_visible(obstacles, ugv, self._config.scenario.onboard,
                               self._config.blockers)
        frames, confirmed = tick + 1, TrackStatus.CONFIRMED
        tracks = tuple(
            _track(o.id, o.x, o.y, o.vx, o.vy, _ZERO_COVARIANCE, o.radius, confirmed, frames,
                   frames, ())
            for o, ok in zip(obstacles, seen.tolist(), strict=True) if ok)
        return TrackList(tick=tick, t=t, stamp_ns=0, tracks=tracks, source_tick=tick,
                         source_t=t)


class UgvPerception:
    """Perception on the robot: the onboard tracks alone (``onboard.platforms =
    "onboard"``) or fused with the drone's list as it arrived (``"fused"``).

    This is what the second observer process (``uav-observer --platform ugv``) and the
    in-process runner publish to the planner: still one track list.
    """

    def __init__(self, scenario: Scenario, terrain: TerrainMap | None = None,
                 drone_link: Feed[TrackList] | None = None) -> None:
        from uav_observer.fusion import TrackFusion
        from uav_observer.kalman import Kinematics

        self.platforms = scenario.onboard.platforms
        self.drone_link = drone_link
        """``links.tracks`` (protocol.links.link_feed), the drone's list as the robot
        receives it (lockstep, in-process); None: it arrives as it was sent (realtime, where
        the drone's side holds it)."""
        self.tracks_stale = scenario.timing.tracks_stale
        self.onboard = OnboardObserver(scenario, terrain)
        kinematics = Kinematics("cv", scenario.obstacles.max_acceleration,
                                process_noise=scenario.tracker.process_noise)
        self.fusion = TrackFusion(kinematics, scenario.tracker.gate_probability)

    def update(self, drone: TrackList | None, obstacles: tuple[ObstacleTruth, ...],
               ugv: VehicleState, tick: int, t: float) -> TrackList:
        """One world frame: sense on board, then fuse with ``drone``, the drone's list sent
        this frame (None: none), over ``drone_link``: a list older than
        ``timing.tracks_stale`` is left out, the robot going on its own sensor alone."""
        own = self.onboard.update(obstacles, ugv, tick, t)
        if self.platforms == "onboard":
            return own
        link = self.drone_link
        if link is not None:
            if drone is None:
                link.collect(t)
            else:
                link.step(drone, drone.t, t, message_size(drone) if link.channel.needs_size
                          else 0)
            drone = link.fresh(t, self.tracks_stale)
        return self.fusion.fuse(drone, own, tick, t)
