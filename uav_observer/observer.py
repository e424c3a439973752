"""The observer core: truth and UAV pose in, a ``TrackList`` out, once per world frame.

``Observer.update(obstacles, uav, tick, t) -> TrackList`` (docs/design.md, "Functional core").

- :class:`IdealObserver`: the paper's assumption. Every true obstacle, anywhere, is a
  confirmed track with its true state and radius, zero covariance and track id = obstacle
  id.
- :class:`TrackerObserver`: the sensor model (:mod:`sensor`) feeding the tracker
  (:mod:`tracker`), with the sensor's own rate and latency.

Timing of :class:`TrackerObserver`. At world frame ``tick`` the sensor takes a frame when
:func:`sensor_fires` says so; the frame waits in a FIFO until ``sensor.latency`` seconds
have passed (``frame.t + latency <= t``), and only then reaches the tracker. So the tracks
published at frame k describe the world at the sensor frame ``source_tick``, latency
seconds earlier: they are not extrapolated to ``t`` (the receiver can, from
``source_tick``).

On a world frame where no sensor frame reaches the tracker (the sensor did not fire, or
its frame is still in the FIFO), the observer republishes the last list's tracks
unchanged, with the new ``tick`` and ``t`` and the old ``source_tick``: no prediction, so
a track's state always belongs to its ``source_tick``. Before the first sensor frame has
reached the tracker the list is empty with ``source_tick = 0`` and ``blind`` set.
``hits`` and ``age`` count sensor frames. ``stamp_ns`` is 0: the process shell stamps it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from protocol.codec import builder
from protocol.messages import (
    SCHEMA_VERSION,
    ObstacleTruth,
    Track,
    TrackList,
    TrackStatus,
    VehicleState,
)
from protocol.scenario import Scenario
from uav_observer.sensor import SensorFrame, sense, sensor_fires
from uav_observer.sensors import make_sensor
from uav_observer.tracker import Tracker, TrackerState
from uav_observer.tracks import FloatArray, IntArray, TrackSet

__all__ = [
    "IdealObserver",
    "Observer",
    "ObserverState",
    "TrackerObserver",
    "advance",
    "make_observer",
    "to_protocol_tracks",
]

SENSOR_STREAM = 1
"""The sensor's random stream: ``default_rng([scenario.seed, SENSOR_STREAM])``."""

_ZERO_COVARIANCE = (0.0,) * 16
_track = builder(Track)
"""Track(id, x, y, vx, vy, covariance, radius, status, hits, age, measurement)."""
_track_list = builder(TrackList)
"""TrackList(tick, t, stamp_ns, tracks, source_tick, source_stamp_ns, source_t,
schema_version, blind): one a world frame."""
_TIME_EPS = 1e-9


class Observer(Protocol):
    """What the observer process shell and the in-process runner call once per frame."""

    def update(
        self, obstacles: tuple[ObstacleTruth, ...], uav: VehicleState, tick: int, t: float
    ) -> TrackList: ...


class IdealObserver:
    """Perfect perception: the truth as confirmed tracks (the paper's assumption)."""

    def update(
        self, obstacles: tuple[ObstacleTruth, ...], uav: VehicleState, tick: int, t: float
    ) -> TrackList:
        """Every obstacle as a track; ``uav`` is not used (the paper sees everything).

        ``hits`` and ``age`` are ``tick + 1``: every obstacle has been seen on every frame.
        """
        frames, confirmed = tick + 1, TrackStatus.CONFIRMED
        tracks = tuple(
            _track(o.id, o.x, o.y, o.vx, o.vy, _ZERO_COVARIANCE, o.radius, confirmed, frames,
                   frames, ())
            for o in obstacles
        )
        return TrackList(tick=tick, t=t, stamp_ns=0, tracks=tracks, source_tick=tick, source_t=t)


def to_protocol_tracks(tracks: TrackSet, publish_tentative: bool) -> tuple[Track, ...]:
    """Protocol ``Track`` messages: the confirmed tracks, and the tentative ones if asked."""
    n = len(tracks)
    confirmed = tracks.confirmed.tolist()
    if n == 0 or not (publish_tentative or any(confirmed)):
        return ()
    if tracks.blocks is not None and tracks.dim == 4:
        return _packed_protocol_tracks(tracks.blocks, confirmed, publish_tentative)
    # whole columns to Python at once; the tentative ones are skipped in the loop below
    states = tracks.x[:, :4].tolist()
    covariances = (tracks.P if tracks.dim == 4 else tracks.P[:, :4, :4]).reshape(n, 16).tolist()
    status = {True: TrackStatus.CONFIRMED, False: TrackStatus.TENTATIVE}
    return tuple(
        _track(track_id, s[0], s[1], s[2], s[3], tuple(cov), radius, status[ok], hits, age,
               tuple(z))
        for track_id, s, cov, radius, ok, hits, age, z in zip(
            tracks.ids.tolist(), states, covariances, tracks.radius.tolist(), confirmed,
            tracks.hits.tolist(), tracks.age.tolist(), tracks.z.tolist(), strict=True)
        if ok or publish_tentative
    )


def _packed_protocol_tracks(blocks: tuple[FloatArray, IntArray], confirmed: list[bool],
                            publish_tentative: bool) -> tuple[Track, ...]:
    """:func:`to_protocol_tracks` of a packed CV set: each block to Python in one call,
    a track's row ``x (4) | P (16) | z (2) | radius``, ``ids | hits | history | misses |
    age``."""
    status = {True: TrackStatus.CONFIRMED, False: TrackStatus.TENTATIVE}
    return tuple(
        _track(ints[0], f[0], f[1], f[2], f[3], tuple(f[4:20]), f[22], status[ok], ints[1],
               ints[4], (f[20], f[21]))
        for f, ints, ok in zip(blocks[0].tolist(), blocks[1].tolist(), confirmed, strict=True)
        if ok or publish_tentative
    )


@dataclass(frozen=True, slots=True, eq=False)
class ObserverState:
    """What :class:`TrackerObserver` carries between world frames."""

    tracker: TrackerState
    pending: tuple[SensorFrame, ...] = ()
    """Sensor frames taken but still inside the latency (oldest first)."""
    tracks: tuple[Track, ...] = ()
    """The tracks last published."""
    source_tick: int = 0
    """The sensor frame those tracks were computed from."""
    last_frame: SensorFrame | None = None
    """The sensor frame the tracker saw last (its footprint tells what was visible)."""


class TrackerObserver:
    """Sensor model + Kalman tracker: what the helper drone really publishes."""

    def __init__(self, scenario: Scenario, tracker: Tracker | None = None) -> None:
        self._scenario = scenario
        self._tracker = tracker if tracker is not None else Tracker.from_scenario(scenario)
        self._rng = np.random.default_rng([scenario.seed, SENSOR_STREAM])
        self._sensor = make_sensor(scenario.sensor)
        self._state = ObserverState(self._tracker.initial_state())

    @property
    def state(self) -> ObserverState:
        """The state after the last :meth:`update`."""
        return self._state

    def update(
        self, obstacles: tuple[ObstacleTruth, ...], uav: VehicleState, tick: int, t: float
    ) -> TrackList:
        """One world frame: maybe sense, feed the frames whose latency has passed, publish."""
        s = self._scenario
        pending = self._state.pending
        if sensor_fires(tick, s.map.dt, s.sensor.rate):
            detections, footprint = sense(obstacles, uav, s.sensor, self._rng,
                                          s.obstacles.radius, self._sensor)
            pending = (*pending, SensorFrame(tick, t, detections, footprint))
        self._state = advance(self._state, self._tracker, pending, t, s.sensor.latency,
                              s.tracker.publish_tentative)
        return self._published(tick, t)

    def _published(self, tick: int, t: float) -> TrackList:
        state = self._state
        last = state.last_frame  # None before the first sensor frame: time 0
        # tick, t, stamp_ns, tracks, source_tick, source_stamp_ns, source_t, schema, blind
        published: TrackList = _track_list(tick, t, 0, state.tracks, state.source_tick, 0,
                                           0.0 if last is None else last.t, SCHEMA_VERSION,
                                           last is None)
        return published

    def update_external(self, frames: tuple[SensorFrame, ...], tick: int, t: float
                        ) -> TrackList:
        """One world frame with a real detector's frames instead of the sensor model:
        they are tracked like sensed ones (``sensor.latency`` still applies)."""
        s = self._scenario
        self._state = advance(self._state, self._tracker, (*self._state.pending, *frames), t,
                              s.sensor.latency, s.tracker.publish_tentative)
        return self._published(tick, t)


def advance(
    state: ObserverState,
    tracker: Tracker,
    pending: tuple[SensorFrame, ...],
    t: float,
    latency: float,
    publish_tentative: bool,
) -> ObserverState:
    """Feed the tracker every pending frame with ``frame.t + latency <= t``, oldest first."""
    ready = [f for f in pending if f.t + latency <= t + _TIME_EPS]
    if not ready:
        return ObserverState(state.tracker, pending, state.tracks, state.source_tick,
                             state.last_frame)
    tracker_state = state.tracker
    for frame in ready:
        tracker_state = tracker.update(tracker_state, frame.detections, frame.t)
    waiting = pending[len(ready):]
    tracks = to_protocol_tracks(tracker_state.tracks, publish_tentative)
    return ObserverState(tracker_state, waiting, tracks, ready[-1].tick, ready[-1])


def make_observer(scenario: Scenario) -> IdealObserver | TrackerObserver:
    """The observer ``scenario.sensor.perception`` asks for; a ``sensor.footprint`` that
    names no sensor model is refused here even for ideal perception (the pictures draw it)."""
    make_sensor(scenario.sensor)
    if scenario.sensor.perception == "ideal":
        return IdealObserver()
    return TrackerObserver(scenario)
