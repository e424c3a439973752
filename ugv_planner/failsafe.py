"""When the planner must stop the UGV instead of planning: the failsafe, as pure logic.

The process shell feeds it the arrival times (monotonic wall seconds) of the newest
tracks and telemetry and whether the observer's liveliness token is alive; it answers
with the reason to command a stop, or None (plan on the tracks; in lockstep, wait for
them when they have not come yet). No clock, no I/O: every transition is a unit test.

In lockstep no wall-clock reason ever stops the UGV: a process stalled in wall time
(SIGSTOP, a starved CPU, a link that lost its lease) changes nothing in simulation time,
so the planner waits for frame k's tracks however long it takes, and only says why
(:func:`lockstep_wait_reason`, for its log). A process that died for good ends the run
at world_sim, which gives up waiting for the setpoint (exit 5).

- ``vehicle heartbeat lost``: a vehicle link (``--vehicle-link``) stopped beating.
- ``telemetry stale`` (realtime): the newest own telemetry is older than
  ``timing.telemetry_stale`` simulated seconds.
- ``observer lost``: the observer's token went away after it was seen, or never came
  within ``observer_grace`` s of the first frame (at start its token may reach the
  planner a moment after world_sim, which waited for it, sent frame 0).
- ``tracks stale``: realtime, the newest tracks are older than ``timing.tracks_stale``
  simulated seconds (or none came); lockstep (a wait, not a stop), frame k's tracks have
  not come within ``track_wait`` wall seconds of frame k's telemetry.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum, StrEnum

from protocol.messages import TrackList
from protocol.scenario import PlannerConfig, TimingConfig

__all__ = [
    "held_while_blind",
    "LOCKSTEP_TRACK_WAIT",
    "OBSERVER_GRACE",
    "FailsafeConfig",
    "FailsafeLatch",
    "FailsafeReason",
    "LatchChange",
    "ObserverPresence",
    "failsafe_reason",
    "lockstep_wait_reason",
]

OBSERVER_GRACE = 1.0
"""Seconds after the first frame within which a never-seen observer is waited for."""
LOCKSTEP_TRACK_WAIT = 0.75
"""Lockstep: after this fraction of ``timing.lockstep_timeout`` (wall time) without frame
k's tracks the planner says it is still waiting (it never stops for it)."""


class FailsafeReason(StrEnum):
    """Why the planner commands a stop (the words of its log line)."""

    VEHICLE_LOST = "vehicle heartbeat lost"
    TELEMETRY_STALE = "telemetry stale"
    OBSERVER_LOST = "observer lost"
    TRACKS_STALE = "tracks stale"


@dataclass(frozen=True, slots=True)
class FailsafeConfig:
    """The failsafe's thresholds, from ``timing``."""

    lockstep: bool
    tracks_stale: float
    """Simulated seconds (``timing.tracks_stale``)."""
    telemetry_stale: float
    """Simulated seconds (``timing.telemetry_stale``)."""
    speed_factor: float
    """Simulated seconds per wall second: ages are measured in wall time."""
    track_wait: float
    """Lockstep: wall seconds frame k's tracks are waited for."""
    observer_grace: float = OBSERVER_GRACE

    @classmethod
    def from_timing(cls, timing: TimingConfig) -> FailsafeConfig:
        return cls(timing.mode == "lockstep", timing.tracks_stale, timing.telemetry_stale,
                   timing.speed_factor, LOCKSTEP_TRACK_WAIT * timing.lockstep_timeout)


@dataclass(frozen=True, slots=True)
class ObserverPresence:
    """Whether the observer was ever seen, and when the first frame came (wall s)."""

    seen: bool = False
    first_frame_at: float | None = None

    def update(self, alive: bool, now: float) -> ObserverPresence:
        """The presence after a look at the token at ``now``, on a frame."""
        first = self.first_frame_at if self.first_frame_at is not None else now
        return ObserverPresence(self.seen or alive, first)

    def lost(self, alive: bool, now: float, grace: float) -> bool:
        """The token is gone after it was seen, or never came within ``grace`` s."""
        if alive:
            return False
        waited = 0.0 if self.first_frame_at is None else now - self.first_frame_at
        return self.seen or waited > grace


def failsafe_reason(now: float, last_tracks: float | None, last_telemetry: float,
                    observer_lost: bool, config: FailsafeConfig,
                    vehicle_lost: bool = False) -> FailsafeReason | None:
    """The reason to stop at wall time ``now``, or None.

    ``last_tracks`` is when the tracks to plan on arrived (None: none; in lockstep the
    tracks of the telemetry's frame), ``last_telemetry`` when the own telemetry of the
    frame arrived (wall s).
    """
    if config.lockstep:
        return None  # plan on frame k's tracks, or wait for them: never a wall-clock stop
    if vehicle_lost:
        return FailsafeReason.VEHICLE_LOST
    # ages in simulated seconds: (now - arrival) x speed_factor
    if (now - last_telemetry) * config.speed_factor > config.telemetry_stale:
        return FailsafeReason.TELEMETRY_STALE
    if observer_lost:
        return FailsafeReason.OBSERVER_LOST
    if last_tracks is None or (now - last_tracks) * config.speed_factor > config.tracks_stale:
        return FailsafeReason.TRACKS_STALE
    return None


def lockstep_wait_reason(now: float, last_telemetry: float, observer_lost: bool,
                         config: FailsafeConfig) -> FailsafeReason | None:
    """Lockstep, frame k's tracks not here: what realtime would stop for, to log while
    waiting (None: not waited long enough to say so)."""
    if observer_lost:
        return FailsafeReason.OBSERVER_LOST
    if now - last_telemetry > config.track_wait:
        return FailsafeReason.TRACKS_STALE
    return None


class LatchChange(Enum):
    """What a new decision did to the failsafe: the shell logs each change once."""

    NONE = "none"
    ENTERED = "entered"
    """A stop began, or its reason changed."""
    CLEARED = "cleared"
    """Planning resumes."""


@dataclass(frozen=True, slots=True)
class FailsafeLatch:
    """The failsafe in force ('' while planning)."""

    reason: str = ""

    def step(self, reason: str) -> tuple[FailsafeLatch, LatchChange]:
        """The latch after a decision: ``reason`` to stop, '' to plan."""
        if reason == self.reason:
            return self, LatchChange.NONE
        change = LatchChange.CLEARED if not reason else LatchChange.ENTERED
        return replace(self, reason=reason), change


def held_while_blind(planner: PlannerConfig, tracks: TrackList) -> bool:
    """Whether the UGV holds still this frame instead of planning
    (``planner.wait_while_blind`` and a list whose source has not sensed yet)."""
    return planner.wait_while_blind and tracks.blind
