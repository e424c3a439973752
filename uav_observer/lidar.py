"""A planar lidar on the UGV (``onboard.model = "lidar"``): beams, returns, clusters.

``beams`` beams spread evenly over the field of view (centred on the heading ψ; all round
at 2π) each return the range of the first surface they meet within ``max_range``:

- an obstacle's disc (centre c, radius r), from u along the unit beam direction d:
  ``s = (m·d) - sqrt((m·d)² - (|m|² - r²))`` with ``m = c - u`` (the nearer root; 0 when
  u is inside the disc);
- a static terrain item's inflated body (the union of :func:`uav_observer.onboard.
  terrain_blockers`): the distance from u to the beam's intersection with it (shapely).

Each beam returns with probability ``detection_probability``, its range with N(0, σ_r²)
noise; every beam draws both, returned or not, from the onboard stream
(``default_rng([seed, ONBOARD_STREAM])``), so the draws never depend on the scene.
Returns off the terrain are the map's, not obstacles': they block beams but form no
detection (the drone maps the terrain). The obstacle returns are clustered: consecutive
returns (in beam order, all round across the seam) closer than ``cluster_gap`` are one
object. A cluster of returns on the near side of a disc gives one detection: its radius
is half the cluster's widest span, at least half the beam spacing at that range, and its
centre lies that radius beyond the nearest return, along that return's beam.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray

from protocol.messages import ObstacleTruth, VehicleState
from protocol.scenario import OnboardConfig
from uav_observer.sensor import Detections, obstacle_arrays

if TYPE_CHECKING:
    from uav_observer.onboard import Blockers

__all__ = ["Scan", "beam_angles", "cast_beams", "cluster_returns", "lidar_scan",
           "scan_detections", "sense_lidar"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

TERRAIN = -2
"""The hit id of a beam stopped by static terrain (no id: -1 is a beam with no hit)."""


@dataclass(frozen=True, slots=True, eq=False)
class Scan:
    """One planar scan: per beam its angle from the heading, range and what it hit."""

    angles: FloatArray
    """(beams,) rad from the heading, counter-clockwise towards east."""
    ranges: FloatArray
    """(beams,) m; ``max_range`` where the beam met nothing."""
    hits: IntArray
    """(beams,) the obstacle id hit, ``TERRAIN`` for terrain, -1 for none."""
    max_range: float


def beam_angles(config: OnboardConfig) -> FloatArray:
    """Beam angles (rad) from the heading: centred in ``beams`` equal sectors of the FOV."""
    fov, n = config.field_of_view, config.beams
    return -fov / 2.0 + (np.arange(n) + 0.5) * (fov / n)


def cast_beams(u: tuple[float, float], directions: FloatArray, states: FloatArray,
               radii: FloatArray, max_range: float) -> tuple[FloatArray, IntArray]:
    """Range to the nearest disc along each unit direction (beams, 2), and its index."""
    m = states[:, :2] - np.asarray(u)
    proj = directions @ m.T                              # (beams, n): m·d
    # discriminant of |u + s d - c|² = r²
    disc = proj ** 2 - (np.einsum("ij,ij->i", m, m) - radii ** 2)[None, :]
    root = np.sqrt(np.maximum(disc, 0.0))
    hit = (disc >= 0.0) & (proj + root > 0.0)
    s = np.where(hit, np.maximum(proj - root, 0.0), np.inf)
    if s.shape[1] == 0:
        return np.full(len(directions), np.inf), np.full(len(directions), -1, dtype=np.int64)
    nearest = np.argmin(s, axis=1)
    return s[np.arange(len(s)), nearest], nearest.astype(np.int64)


def _terrain_ranges(u: tuple[float, float], directions: FloatArray, max_range: float,
                    blockers: Blockers) -> FloatArray:
    """Distance along each beam to the terrain (inf where the beam stays clear)."""
    ends = np.asarray(u) + max_range * directions
    starts = np.broadcast_to(np.asarray(u), ends.shape)
    beams = shapely.linestrings(np.stack([starts, ends], axis=1))
    met = shapely.intersection(beams, blockers.context)
    dist = shapely.distance(shapely.points(*u), met)
    return np.where(np.isnan(dist), np.inf, dist)


def lidar_scan(obstacles: tuple[ObstacleTruth, ...], ugv: VehicleState,
               config: OnboardConfig, blockers: Blockers | None = None) -> Scan:
    """The noise-free scan from the UGV's pose (what every beam would return)."""
    angles = beam_angles(config)
    heading = ugv.yaw + angles
    directions = np.column_stack((np.cos(heading), np.sin(heading)))
    states, radii = obstacle_arrays(obstacles)
    u = (ugv.x, ugv.y)
    ranges, nearest = cast_beams(u, directions, states, radii, config.max_range)
    ids = np.array([o.id for o in obstacles], dtype=np.int64)
    hits = ids[nearest] if len(ids) else np.full(len(angles), -1, dtype=np.int64)
    hits = np.where(np.isfinite(ranges), hits, -1)
    if blockers is not None:
        wall = _terrain_ranges(u, directions, config.max_range, blockers)
        hits = np.where(wall < ranges, TERRAIN, hits)
        ranges = np.minimum(ranges, wall)
    beyond = ranges > config.max_range
    return Scan(angles, np.where(beyond, config.max_range, ranges),
                np.where(beyond, -1, hits), config.max_range)


def cluster_returns(points: FloatArray, gap: float, all_round: bool) -> IntArray:
    """A cluster label per return (beam order): a new cluster wherever two consecutive
    returns are ``gap`` apart or more; all round, the last joins the first across the seam."""
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    apart = np.hypot(*(points[1:] - points[:-1]).T) >= gap
    labels = np.concatenate(([0], np.cumsum(apart))).astype(np.int64)
    if all_round and labels[-1] > 0 and math.dist(points[0], points[-1]) < gap:
        labels[labels == labels[-1]] = 0
    return labels


def scan_detections(scan: Scan, measured: FloatArray, returned: BoolArray, ugv: VehicleState,
                    config: OnboardConfig) -> Detections:
    """The obstacle returns of ``scan`` (ranges ``measured``) clustered into detections."""
    keep = np.flatnonzero(returned & (scan.hits >= 0))
    heading = ugv.yaw + scan.angles[keep]
    d = np.column_stack((np.cos(heading), np.sin(heading)))
    r = measured[keep]
    points = np.array([ugv.x, ugv.y]) + r[:, None] * d
    labels = cluster_returns(points, config.cluster_gap, config.field_of_view >= 2 * math.pi)
    spacing = config.field_of_view / config.beams
    centres, radii, ids = [], [], []
    for label in np.unique(labels):
        members = np.flatnonzero(labels == label)
        p = points[members]
        span = float(np.max(np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))))
        near = members[np.argmin(r[members])]
        radius = max(span / 2.0, r[near] * spacing / 2.0)
        centres.append(points[near] + radius * d[near])
        radii.append(radius)
        ids.append(int(scan.hits[keep[near]]))
    return Detections(np.array(centres).reshape(-1, 2), np.array(radii, dtype=float),
                      np.array(ids, dtype=np.int64))


def sense_lidar(obstacles: tuple[ObstacleTruth, ...], ugv: VehicleState,
                config: OnboardConfig, rng: np.random.Generator,
                blockers: Blockers | None = None) -> Detections:
    """One lidar frame: the scan, each beam's draws, the clustered detections."""
    n = config.beams
    # draws for every beam, in beam order: return?, range noise
    returns = rng.random(n) < config.detection_probability
    noise = rng.normal(0.0, 1.0, n) * config.range_noise
    scan = lidar_scan(obstacles, ugv, config, blockers)
    measured = np.maximum(scan.ranges + noise, 0.0)
    return scan_detections(scan, measured, returns & (scan.hits != -1), ugv, config)
