"""The scenario's links in the in-process loop, as the process shells apply them.

Each link is a :class:`protocol.links.Feed` on its own seeded stream. Per frame k (time
t_k) the sender offers its message stamped with its own time, and the receiver uses the
newest delivered: the observer places its sensor frame with the newest drone pose it
holds (none yet: it senses nothing); the planner stops the UGV (a failsafe command, as the process)
when its newest tracks are older than ``timing.tracks_stale`` or its telemetry older than
``timing.telemetry_stale``; the autopilot gets a setpoint only in a frame where a newer
one arrived (otherwise its setpoint-loss timeout runs). A perfect link (no stage) runs
the same code and hands every message over in its own frame, so a scenario without links
runs as if there were none.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from protocol.links import (
    LINK_NAMES,
    TIME_EPSILON,
    CommandLink,
    Feed,
    PlannerLinks,
    PoseLink,
    link_feed,
)
from protocol.messages import (
    ObstacleTruth,
    PlanState,
    TrackList,
    VehicleState,
    VelocityCommand,
)
from protocol.scenario import Scenario

__all__ = ["LINK_COLUMNS", "POSE_COLUMNS", "EpisodeLinks", "failsafe_stop", "link_columns"]

_WHAT = ("lost", "late", "reordered")
LINK_COLUMNS = [f"links_{name}_{what}" for name in LINK_NAMES[:3] for what in _WHAT]
"""Episode-row columns, filled when a cell has an imperfect link."""
POSE_COLUMNS = [f"links_uav_pose_{what}" for what in _WHAT]
"""Also there when a cell has an imperfect drone-pose link."""


def link_columns(scenarios: Iterable[Scenario]) -> list[str]:
    """The ``links_*`` columns of a sweep over ``scenarios`` (none when all are perfect)."""
    cells = list(scenarios)
    if all(s.links.perfect for s in cells):
        return []
    return LINK_COLUMNS + (POSE_COLUMNS if any(not s.links.uav_pose.perfect for s in cells)
                           else [])


class EpisodeLinks:
    """The four links of one episode."""

    def __init__(self, scenario: Scenario) -> None:
        self.planner = PlannerLinks(scenario)
        self.tracks, self.telemetry = self.planner.tracks, self.planner.telemetry
        if scenario.onboard.platforms == "fused":  # the drone's list, into the robot's side
            self.tracks = link_feed(scenario, "tracks")
        self.autopilot = CommandLink(scenario)
        self.command = self.autopilot.feed
        self.observer = PoseLink(scenario)
        self.uav_pose = self.observer.feed
        self._timing = scenario.timing
        used: tuple[Feed[Any], ...] = (self.planner.tracks, self.telemetry, self.command,
                                          self.uav_pose)
        self._identity = all(feed.channel.perfect for feed in used)
        """Every link these methods use is perfect: a message is delivered in the frame it
        is sent, so only the stamps' rules are left (kept here, without the channels)."""
        self._newest_tracks: tuple[float, TrackList] | None = None
        self._newest_command: tuple[float, VelocityCommand] | None = None

    def observe(self, obstacles: tuple[ObstacleTruth, ...], uav: VehicleState, t: float
                ) -> tuple[tuple[ObstacleTruth, ...], VehicleState] | None:
        """What the observer senses at ``t`` (protocol.links.PoseLink, as the process)."""
        if self._identity:  # the pose held is the one sent now: the truth as it is
            return obstacles, uav
        return self.observer.observe(obstacles, uav, t)

    def plan_inputs(self, tracks: TrackList, ugv: VehicleState, t: float
                    ) -> tuple[TrackList | None, VehicleState | None, str]:
        """What the planner has at ``t`` (protocol.links.PlannerLinks, as the process)."""
        if not self._identity:
            return self.planner.plan_inputs(tracks, ugv, t)
        # Feed's rules for a message delivered at once: the telemetry is sent now, so
        # fresh; the tracks are the newest by their stamp, fresh when that is recent
        if self._timing.telemetry_stale + TIME_EPSILON < 0.0:
            return None, None, "telemetry stale (link)"
        newest = self._newest_tracks
        if newest is None or not tracks.t < newest[0]:
            newest = self._newest_tracks = (tracks.t, tracks)
        if t - newest[0] > self._timing.tracks_stale + TIME_EPSILON:
            return None, None, "tracks stale (link)"
        return newest[1], ugv, ""

    def deliver_command(self, command: VelocityCommand) -> VelocityCommand | None:
        """The setpoint that reaches the autopilot this frame, None when no newer one did."""
        if not self._identity:
            return self.autopilot.deliver(command, command.t)
        newest = self._newest_command
        if newest is not None and command.t < newest[0]:
            return None  # older than the one in force (Feed: reordered, not used)
        self._newest_command = (command.t, command)
        return command

    def counts(self) -> dict[str, int]:
        """``links_<name>_<lost|late|reordered>`` (lost includes queue overflow) when a
        link has a stage; the drone-pose link's only when it has one."""
        if all(getattr(self, name).channel.perfect for name in LINK_NAMES):
            return {}
        out: dict[str, int] = {}
        names = LINK_NAMES if not self.uav_pose.channel.perfect else LINK_NAMES[:3]
        for name in names:
            c = getattr(self, name).summary()
            out[f"links_{name}_lost"] = c.get("lost", 0) + c.get("overflow", 0)
            out[f"links_{name}_late"] = c.get("late", 0)
            out[f"links_{name}_reordered"] = c.get("reordered", 0)
        return out


def failsafe_stop(tick: int, t: float) -> tuple[VelocityCommand, PlanState]:
    """The planner's stop command and its plan record (case -1), as the process sends."""
    return VelocityCommand(tick, t, 0.0, 0.0), PlanState.stopped(tick, t)
