"""Message types exchanged between processes (docs/design.md, "Processes and messages").

Every message is a frozen dataclass carrying ``tick`` (frame index), ``t`` (simulation
time, s) and ``stamp_ns`` (wall clock when produced, ns, for latency figures), plus a
``schema_version`` that the codec checks. Positions are in the local NED map frame (m),
velocities in m/s. Sequences are tuples so that messages stay hashable and immutable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

ADDED_LATER = {"added_later": True}
"""Field metadata: a field added after recordings were made; a payload without it decodes
to its default (protocol.codec), so older recordings still replay."""

__all__ = [
    "SCHEMA_VERSION",
    "Detection",
    "Detections",
    "EventKind",
    "Message",
    "ObstacleTruth",
    "PlanState",
    "Track",
    "TrackList",
    "TrackStatus",
    "VehicleState",
    "VelocityCommand",
    "WorldEvent",
    "WorldTruth",
]

SCHEMA_VERSION = 1


class EventKind(StrEnum):
    """What a :class:`WorldEvent` reports."""

    COLLISION = "collision"
    WAYPOINT_REACHED = "waypoint_reached"
    GOAL_REACHED = "goal_reached"
    TIMEOUT = "timeout"


class TrackStatus(StrEnum):
    """Track life cycle: tentative until M of N hits, then confirmed."""

    TENTATIVE = "tentative"
    CONFIRMED = "confirmed"


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Pose and velocity of a vehicle body, local NED."""

    x: float
    y: float
    z: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    yaw: float = 0.0
    """Heading, rad, from north towards east."""


@dataclass(frozen=True, slots=True)
class ObstacleTruth:
    """One obstacle's true state: centre (m), velocity (m/s) and body radius (m)."""

    id: int
    x: float
    y: float
    vx: float
    vy: float
    radius: float


@dataclass(frozen=True, slots=True)
class WorldTruth:
    """Ground truth at frame ``tick``: published on ``world/truth``."""

    tick: int
    t: float
    stamp_ns: int
    obstacles: tuple[ObstacleTruth, ...]
    ugv: VehicleState
    uav: VehicleState
    waypoint_index: int = 0
    """Index of the waypoint the UGV is heading for (the global path's progress)."""
    schema_version: int = SCHEMA_VERSION


@dataclass(frozen=True, slots=True)
class WorldEvent:
    """Something that happened in the world: published on ``world/events``."""

    tick: int
    t: float
    stamp_ns: int
    kind: EventKind
    obstacle_id: int = -1
    """Obstacle involved in a collision, -1 when none."""
    waypoint_index: int = -1
    """Waypoint reached, -1 when none."""
    distance: float = 0.0
    """Centre distance at a collision (m), distance to goal at a timeout (m); at a
    collision with terrain, the gap between the bodies (m, < 0)."""
    terrain_id: str = ""
    """Static item hit at a collision (``terrain.discs[0]``), "" when none."""
    schema_version: int = SCHEMA_VERSION


@dataclass(frozen=True, slots=True)
class Track:
    """One tracked obstacle as the helper drone estimates it.

    ``covariance`` is the 4x4 state covariance of (x, y, vx, vy), row-major, 16 floats.
    """

    id: int
    x: float
    y: float
    vx: float
    vy: float
    covariance: tuple[float, ...]
    radius: float
    status: TrackStatus = TrackStatus.CONFIRMED
    hits: int = 1
    age: int = 1
    """Frames since the track was initiated."""
    measurement: tuple[float, ...] = ()
    """(x, y) of the last detection associated with the track (m), the raw input a
    planner may use instead of the filtered state; empty when the producer has none."""


@dataclass(frozen=True, slots=True)
class TrackList:
    """The observer's output for one frame: published on ``uav/tracks``.

    ``source_tick``, ``source_t`` and ``source_stamp_ns`` identify the truth frame (or
    sensor frame) the tracks were computed from, so the receiver can measure the
    pipeline's age and stamp the positions with the time they were true.
    """

    tick: int
    t: float
    stamp_ns: int
    tracks: tuple[Track, ...]
    source_tick: int = 0
    source_stamp_ns: int = 0
    source_t: float = math.nan
    """Simulation time of the sensor frame (s), when the track positions were true; left
    out (NaN), the list is fresh: ``t``."""
    schema_version: int = SCHEMA_VERSION
    blind: bool = False
    """True while the source has not yet had a first sensor frame: an empty list then
    means "nothing seen yet", not "nothing there". Last, so positional construction and
    a payload from an older build (it decodes as False) keep working."""

    def __post_init__(self) -> None:
        if math.isnan(self.source_t):
            object.__setattr__(self, "source_t", self.t)


@dataclass(frozen=True, slots=True)
class VelocityCommand:
    """A velocity setpoint for the UGV (m/s, local NED): what the planner core returns.

    On the wire it travels as MAVLink SET_POSITION_TARGET_LOCAL_NED with ``time_boot_ms``
    derived from ``t``, which correlates the setpoint with its frame.
    """

    tick: int
    t: float
    vx: float
    vy: float
    vz: float = 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class PlanState:
    """The planner's decision for one frame: published on ``ugv/plan`` for recorders.

    ``case`` is the paper's case 1..6 (0 for planners without cases, -1 for a failsafe
    stop); ``most_critical_obstacle`` is a track id or -1; ``intermediate_target`` is
    empty when the robot heads for the waypoint itself. Built by keyword only (nine
    fields of which five are numbers: a positional call misplaces one silently), or by
    :meth:`stopped`.
    """

    tick: int
    t: float
    stamp_ns: int = 0
    """Wall-clock stamp (ns); 0 from a planner core: its shell stamps it when it sends."""
    case: int
    most_critical_obstacle: int = -1
    intermediate_target: tuple[float, ...] = field(default=())
    waypoint_index: int = 0
    vx: float = 0.0
    vy: float = 0.0
    critical_radius: float = field(default=0.0, metadata=ADDED_LATER)
    """The r_ca the decision used (m); 0 for planners without one."""
    density: float = field(default=-1.0, metadata=ADDED_LATER)
    """The environmental density r_ca was chosen for (1/m², ``critical_radius = "auto"``);
    -1 when none was (a fixed r_ca, or no estimate yet)."""
    schema_version: int = SCHEMA_VERSION

    @classmethod
    def stopped(cls, tick: int, t: float, stamp_ns: int = 0) -> PlanState:
        """A failsafe stop (case -1, zero velocity): no decision was made this frame."""
        return cls(tick=tick, t=t, stamp_ns=stamp_ns, case=-1)


Message = WorldTruth | WorldEvent | TrackList | PlanState


@dataclass(frozen=True, slots=True)
class Detection:
    """One obstacle a detector saw, in the map frame (local NED)."""

    x: float
    y: float
    radius: float = 0.25
    """Body radius (m)."""
    covariance: tuple[float, ...] = ()
    """2 x 2 position covariance (m^2, row-major: xx, xy, yx, yy); () when unknown."""


@dataclass(frozen=True, slots=True)
class Detections:
    """One detector frame on ``uav/detections``: what a (real) detector saw at time ``t``.

    ``t`` is simulation time (s) of the image the detections come from, ``tick`` its
    frame; ``uav-observer --detections external`` tracks these instead of simulating a
    sensor.
    """

    tick: int
    t: float
    stamp_ns: int
    detections: tuple[Detection, ...]
    schema_version: int = SCHEMA_VERSION
