"""The helper drone's sensor model: footprint, noise, misses, clutter and frame timing.

Pure functions; the only randomness is the :class:`numpy.random.Generator` passed in,
which the observer builds as ``numpy.random.default_rng([scenario.seed, 1])`` (stream 1;
the obstacle motion uses other streams, so sensor settings never change the world).

Footprint (what the drone sees, on the ground plane): the sensor model named by
``sensor.footprint`` places it for the UAV's pose (:mod:`uav_observer.sensors`: the
built-in ``circle`` and ``camera``, or a user's own); :mod:`uav_observer.footprint` holds
the shapes.

Per sensor frame, every true obstacle whose centre lies in the footprint is detected
with probability ``p_d``; a detection is the centre plus N(0, sigma^2 I) noise
(``sensor.position_noise``) and the radius plus N(0, sigma_r^2) (``sensor.radius_noise``,
floored at 0). Clutter: Poisson(``clutter_rate``) false detections uniform in the
footprint, with the obstacles' nominal radius (plus the same radius noise).
The draws are made for every obstacle in the truth, in order, whether it is in view or
not, so one obstacle's detections do not depend on where the others are.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from itertools import compress

import numpy as np
from numpy.typing import NDArray

from protocol.messages import ObstacleTruth, VehicleState
from protocol.scenario import SensorConfig
from uav_observer.footprint import Disc, Footprint
from uav_observer.sensor_loops import disc_detections
from uav_observer.sensors import Sensor, make_sensor
from uav_observer.truth_table import truth_table

__all__ = [
    "Detections",
    "Footprint",
    "SensorFrame",
    "footprint_of",
    "obstacle_arrays",
    "sense",
    "sensor_fires",
    "visible_obstacle_ids",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_TIME_EPS = 1e-9
"""Tolerance (s, or frames) on floating-point frame times such as 3 * 0.1."""


@dataclass(frozen=True, slots=True, eq=False)
class Detections:
    """One sensor frame's detections, stacked.

    ``positions`` (n, 2) (m), ``radii`` (n,) (m). ``truth_ids`` (n,) names the obstacle
    each detection came from, -1 for clutter: for tests and metrics only, the tracker
    never reads it (a real sensor does not know it).
    """

    positions: FloatArray
    radii: FloatArray
    truth_ids: IntArray

    def __len__(self) -> int:
        return int(self.radii.shape[0])

    def select(self, index: IntArray | NDArray[np.bool_]) -> Detections:
        """The detections picked by an index array or boolean mask."""
        return Detections(self.positions[index], self.radii[index], self.truth_ids[index])

    @classmethod
    def empty(cls) -> Detections:
        """No detections."""
        return cls(np.empty((0, 2)), np.empty(0), np.empty(0, dtype=np.int64))

    @classmethod
    def from_points(cls, points: FloatArray, radius: float = 0.25) -> Detections:
        """Detections at ``points`` (n, 2) with one radius and unknown origin (-1)."""
        positions = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        n = positions.shape[0]
        return cls(positions, np.full(n, radius), np.full(n, -1, dtype=np.int64))


@dataclass(frozen=True, slots=True, eq=False)
class SensorFrame:
    """What the sensor saw at world frame ``tick``, time ``t`` (s)."""

    tick: int
    t: float
    detections: Detections
    footprint: Footprint


def footprint_of(config: SensorConfig, uav: VehicleState) -> Footprint:
    """The footprint for the UAV's pose, from the sensor model ``config`` names (a caller
    asking every frame builds the model once: :func:`uav_observer.sensors.make_sensor`)."""
    return make_sensor(config).footprint(uav)


def sensor_fires(tick: int, dt: float, rate: float) -> bool:
    """Whether a sensor frame is taken at world frame ``tick``.

    Sensor frame n is due at n / rate (s); it is taken at the first world frame whose
    time ``tick * dt`` has reached it. So rate = 1/dt fires every frame, rate = 1/(2 dt)
    every other frame, and a rate above 1/dt still fires once per world frame (the
    truth changes only once per frame). Frame 0 always fires.
    """
    if tick <= 0:
        return tick == 0
    # number of sensor periods elapsed by time tick*dt, and by the frame before
    now = math.floor(tick * dt * rate + _TIME_EPS)
    before = math.floor((tick - 1) * dt * rate + _TIME_EPS)
    return now > before


def obstacle_arrays(obstacles: tuple[ObstacleTruth, ...]) -> tuple[FloatArray, FloatArray]:
    """Truth as arrays: rows (x, y, vx, vy) of shape (n, 4), and radii (n,)."""
    states, radii, _ = truth_table(obstacles)  # shared with the frame's other readers: read only
    return states, radii


def visible_obstacle_ids(
    obstacles: tuple[ObstacleTruth, ...], footprint: Footprint
) -> frozenset[int]:
    """Ids of the obstacles whose centre lies inside ``footprint``."""
    if not obstacles:
        return frozenset()
    inside = footprint.contains(np.array([(o.x, o.y) for o in obstacles], dtype=np.float64))
    return frozenset(compress([o.id for o in obstacles], inside.tolist()))


def sense(
    obstacles: tuple[ObstacleTruth, ...],
    uav: VehicleState,
    config: SensorConfig,
    rng: np.random.Generator,
    clutter_radius: float,
    sensor: Sensor | None = None,
) -> tuple[Detections, Footprint]:
    """One sensor frame: the detections of ``obstacles`` seen from ``uav``, and the footprint.

    ``clutter_radius`` (m) is the radius reported for clutter (the obstacles' nominal one);
    ``sensor`` is the model ``config`` names, built once by the caller (None: built here).
    """
    footprint = (sensor if sensor is not None else make_sensor(config)).footprint(uav)
    # the metrics read the same frame's arrays (shared: read only)
    states, radii, all_ids = truth_table(obstacles)
    n = len(obstacles)
    # draws for every obstacle, in truth order: detect?, position noise, radius noise
    detected = rng.random(n) < config.detection_probability
    # the position noise's 2n normal draws and then the radius noise's n, in one call (the
    # generator draws them in turn, the same numbers as two calls)
    normal = rng.normal(0.0, 1.0, 3 * n)
    position_noise = normal[:2 * n].reshape(n, 2) * config.position_noise
    radius_noise = normal[2 * n:] * config.radius_noise
    if n and type(footprint) is Disc and _loop_agrees():  # Disc.contains, in the loop
        positions, measured_radii, ids = disc_detections()[0](
            states, radii, all_ids, detected, position_noise, radius_noise, footprint.x,
            footprint.y, footprint.radius**2)
    else:
        keep = detected & footprint.contains(states[:, :2])
        ids = all_ids[keep]
        positions = states[keep, :2] + position_noise[keep]
        measured_radii = np.maximum(radii[keep] + radius_noise[keep], 0.0)
    # clutter: Poisson count, uniform in the footprint
    n_clutter = int(rng.poisson(config.clutter_rate)) if footprint.area > 0 else 0
    clutter = footprint.sample(rng, n_clutter)
    if n_clutter == 0:  # no draws to make, nothing to append (fresh arrays already)
        return Detections(positions=positions, radii=measured_radii, truth_ids=ids), footprint
    clutter_radii = np.maximum(clutter_radius + rng.normal(0.0, 1.0, n_clutter)
                               * config.radius_noise, 0.0)
    detections = Detections(
        positions=np.concatenate((positions, clutter)),
        radii=np.concatenate((measured_radii, clutter_radii)),
        truth_ids=np.concatenate((ids, np.full(n_clutter, -1, dtype=np.int64))),
    )
    return detections, footprint


@functools.cache
def _loop_agrees() -> bool:
    """Whether the disc loop is compiled and, on seeded probes run once per process (which
    also compile or load it), gives the array form's bytes."""
    kernel, compiled = disc_detections()
    if not compiled:
        return False
    for seed in range(3):
        rng = np.random.default_rng([seed, 11])
        table = rng.normal(0.0, 3.0, (9, 5))
        table[seed, 4] = -table[seed, 4] - 1.0  # a radius floored at 0
        ids = np.arange(9, dtype=np.int64)
        # read-only, as the frame's truth table is: the kind of array the frames pass
        table.flags.writeable = ids.flags.writeable = False
        states, radii = table[:, :4], table[:, 4]
        detected = rng.random(9) < 0.8
        noise, radius_noise = rng.normal(0.0, 0.1, (9, 2)), rng.normal(0.0, 0.1, 9)
        disc = Disc(0.5, -0.5, 3.0)
        got = kernel(states, radii, ids, detected, noise, radius_noise,
                                     disc.x, disc.y, disc.radius**2)
        keep = detected & disc.contains(states[:, :2])
        want = (states[keep, :2] + noise[keep],
                np.maximum(radii[keep] + radius_noise[keep], 0.0), ids[keep])
        if any(a.shape != b.shape or a.dtype != b.dtype or a.tobytes() != b.tobytes()
               for a, b in zip(got, want, strict=True)):
            return False
    return True
