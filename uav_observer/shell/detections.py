"""``uav-observer --detections external``: a real detector's frames on ``uav/detections``.

A detector (a camera pipeline on the drone, or ``examples/detector_publisher.py``)
publishes :class:`~protocol.messages.Detections` (msgpack, map frame, simulation time);
the observer tracks them with its Kalman tracker instead of simulating the sensor.
Payloads that do not decode, or that hold a non-finite or negative value, a covariance
that is not 4 values, more than MAX_DETECTIONS detections, or a detection outside the
map by more than a map's size (or with a radius above a map's size), are dropped,
counted (``bad_detections``) and logged (the first, then every LOG_EVERY-th): a finite
x = 1e300 passes every other check and would put a track 1e299 m away. The tracker uses
its configured measurement noise (``sensor.position_noise``); the covariance is checked,
not yet used.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import zenoh

from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.messages import Detection, Detections, VehicleState
from protocol.scenario import MapConfig, Scenario
from protocol.shell.session import Declarations, Inbox
from uav_observer.sensor import Detections as SensedDetections
from uav_observer.sensor import SensorFrame, footprint_of

__all__ = ["ExternalDetections", "check_detections"]

log = logging.getLogger(__name__)

INBOX = 256
MAX_DETECTIONS = 1000
LOG_EVERY = 100


def check_detections(msg: Detections, world: MapConfig | None = None) -> None:
    """ProtocolError naming the first value a tracker must not take; with ``world``, also
    a detection farther off the map than its size, or bigger than it."""
    if not (math.isfinite(msg.t) and msg.t >= 0.0):
        raise ProtocolError(f"Detections.t: {msg.t} is not a finite time >= 0")
    if len(msg.detections) > MAX_DETECTIONS:
        raise ProtocolError(f"Detections: {len(msg.detections)} detections (at most "
                            f"{MAX_DETECTIONS})")
    for i, d in enumerate(msg.detections):
        _check_one(d, f"Detections.detections[{i}]")
        if world is not None:
            _check_in_map(d, world, f"Detections.detections[{i}]")


def _check_in_map(d: Detection, world: MapConfig, path: str) -> None:
    margin = max(world.width, world.height)
    for name, value, size in (("x", d.x, world.width), ("y", d.y, world.height)):
        if not -margin <= value <= size + margin:
            raise ProtocolError(f"{path}.{name}: {value:g} m is off the map [0, {size:g}] "
                                f"by more than {margin:g} m")
    if d.radius > margin:
        raise ProtocolError(f"{path}.radius: {d.radius:g} m is bigger than the map "
                            f"({margin:g} m)")


def _check_one(d: Detection, path: str) -> None:
    if not all(math.isfinite(v) for v in (d.x, d.y, d.radius, *d.covariance)):
        raise ProtocolError(f"{path}: a non-finite value")
    if d.radius <= 0.0:
        raise ProtocolError(f"{path}.radius: {d.radius} is not positive")
    if len(d.covariance) not in (0, 4):
        raise ProtocolError(f"{path}.covariance: expected 4 values (2x2), got "
                            f"{len(d.covariance)}")
    if d.covariance and (d.covariance[0] < 0.0 or d.covariance[3] < 0.0):
        raise ProtocolError(f"{path}.covariance: a negative variance")


class ExternalDetections(Declarations):
    """The subscription and the frames received since the last :meth:`frames` call."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, scenario: Scenario) -> None:
        super().__init__()
        self.scenario = scenario
        self.inbox = Inbox(INBOX)
        self.declare(session.declare_subscriber(keys.uav_detections, self.inbox.callback))
        self.counts = {"detection_frames": 0, "bad_detections": 0}

    def __str__(self) -> str:
        return "external (uav/detections)"

    def frames(self, uav: VehicleState) -> tuple[SensorFrame, ...]:
        """The valid frames waiting, as sensor frames (footprint: the drone's, for metrics)."""
        out = []
        for item in self.inbox.drain():
            try:
                msg = decode(item.payload, Detections)
                check_detections(msg, self.scenario.map)
            except ProtocolError as exc:
                self.counts["bad_detections"] += 1
                if self.counts["bad_detections"] % LOG_EVERY == 1:
                    log.warning("dropped a sample on %s (%d so far): %s", item.key,
                                self.counts["bad_detections"], exc)
                continue
            out.append(self._frame(msg, uav))
            self.counts["detection_frames"] += 1
        return tuple(sorted(out, key=lambda f: f.t))

    def _frame(self, msg: Detections, uav: VehicleState) -> SensorFrame:
        positions = np.array([(d.x, d.y) for d in msg.detections], dtype=np.float64)
        radii = np.array([d.radius for d in msg.detections], dtype=np.float64)
        detections = SensedDetections(positions.reshape(-1, 2), radii,
                                      np.full(len(radii), -1, dtype=np.int64))
        return SensorFrame(msg.tick, msg.t, detections, footprint_of(self.scenario.sensor, uav))
