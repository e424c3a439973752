"""Observation memory: the last four observations of each obstacle in the critical area.

Sec. II-A: "At each frame, the gathered data is kept in the robot for dynamic obstacles
within the critical area, but only the last four data are stored." Each observation is
the paper's (r, φ) relative to the robot with its time, plus the obstacle's absolute
position (x, y) at that time (for the extrapolations of Sec. II-A 2.2) and the track's
velocity (used only when ``PaperParams.track_input == "state"``, see ``critical.py``).

The memory is a plain mapping ``track id -> tuple of observations, oldest first``;
:func:`update_memory` never mutates its input and returns a new dict. An id that is
absent from the track list, not CONFIRMED, or outside the critical area is forgotten.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from protocol.messages import Track, TrackStatus
from ugv_planner.critical import OBSERVATIONS_NEEDED, in_critical_area
from ugv_planner.geometry import Vec

__all__ = ["MEMORY_LENGTH", "Memory", "Observation", "observe", "update_memory"]

MEMORY_LENGTH = OBSERVATIONS_NEEDED
"""Observations kept per obstacle: t0, t0 + Δt, t0 + 2Δt, t0 + 3Δt (Sec. II-A 1)."""


@dataclass(frozen=True, slots=True)
class Observation:
    """One obstacle seen at time ``t`` from the robot."""

    t: float
    """Time the track positions refer to (s): their sensor frame (``planner.observed_at``)."""
    r: float
    """Centre distance from the robot (m): the paper's r_i^t."""
    phi: float
    """Bearing from the robot (rad, atan2 of (dy, dx) in the map frame): φ_i^t."""
    x: float
    """Absolute position (m)."""
    y: float
    vx: float
    """Track velocity (m/s)."""
    vy: float
    radius: float
    """Body radius r_obstacle (m)."""

    @property
    def position(self) -> Vec:
        """Absolute (x, y) (m)."""
        return (self.x, self.y)

    @property
    def robot_position(self) -> Vec:
        """Where the robot was at ``t``, recovered from (r, φ) (m)."""
        return (self.x - self.r * math.cos(self.phi), self.y - self.r * math.sin(self.phi))


Memory = Mapping[int, tuple[Observation, ...]]


def observe(track: Track, robot: Vec, t: float, measured: bool = False) -> Observation:
    """The observation of ``track`` from the robot at ``robot`` (Fig. 2: r and φ), at its
    filtered position or, with ``measured``, at its last raw detection."""
    x, y = position_of(track, measured)
    dx, dy = x - robot[0], y - robot[1]
    return Observation(t, math.hypot(dx, dy), math.atan2(dy, dx), x, y, track.vx, track.vy,
                       track.radius)


def position_of(track: Track, measured: bool) -> Vec:
    """The filtered state's position, or with ``measured`` the last raw detection."""
    if measured and len(track.measurement) == 2:
        return (track.measurement[0], track.measurement[1])
    return (track.x, track.y)


def update_memory(memory: Memory, tracks: Iterable[Track], robot: Vec, t: float,
                  critical_radius: float, measured: bool = False,
                  ) -> dict[int, tuple[Observation, ...]]:
    """Add this frame's observations and drop what the paper does not keep.

    Only CONFIRMED tracks inside the critical area (r <= r_ca - r_obstacle) are stored;
    each keeps at most :data:`MEMORY_LENGTH` observations. With ``measured`` the
    positions are the tracks' raw detections (``PaperParams.track_input``). An
    observation whose time is not later than the last stored one replaces it, so times
    stay strictly increasing.
    """
    updated: dict[int, tuple[Observation, ...]] = {}
    for track in tracks:
        if track.status is not TrackStatus.CONFIRMED:
            continue
        # r as observe() computes it: most tracks are outside, and build no observation
        x, y = position_of(track, measured)
        if not in_critical_area(math.hypot(x - robot[0], y - robot[1]), critical_radius,
                                track.radius):
            continue
        observation = observe(track, robot, t, measured)
        history = memory.get(track.id, ())
        if history and history[-1].t >= t:
            history = history[:-1]
        updated[track.id] = (*history[-(MEMORY_LENGTH - 1):], observation)
    return updated
