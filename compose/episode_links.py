"""The scenario's links in the in-process loop, as the process shells apply them.

Each link is a :class:`protocol.links.Feed` on its own seeded stream. Per frame k (time
t_k) the sender offers its message stamped with its own time, and the receiver uses the
newest delivered: the planner stops the UGV (a failsafe command, as the process) when its
newest tracks are older than ``timing.tracks_stale`` or its telemetry older than
``timing.telemetry_stale``; the autopilot gets a setpoint only in a frame where a newer
one arrived (otherwise its setpoint-loss timeout runs). A perfect link is skipped, so a
scenario without links runs exactly as before.
"""

from __future__ import annotations

from typing import Any

from protocol.errors import ScenarioError
from protocol.links import LINK_NAMES, Feed, PlannerLinks, link_rng
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario

__all__ = ["LINK_COLUMNS", "EpisodeLinks", "check_links_supported", "failsafe_stop"]

LINK_COLUMNS = [f"links_{name}_{what}" for name in LINK_NAMES[:3]
                for what in ("lost", "late", "reordered")]
"""Episode-row columns, filled when a cell has an imperfect link."""


def check_links_supported(scenario: Scenario) -> None:
    """Raise for a link this runner does not model yet (the drone's pose link)."""
    if not scenario.links.uav_pose.perfect:
        raise ScenarioError("links.uav_pose: not modelled yet; only links.tracks, "
                            "links.command and links.telemetry are applied")


class EpisodeLinks:
    """The imperfect links of one episode (None for a perfect one)."""

    def __init__(self, scenario: Scenario) -> None:
        check_links_supported(scenario)
        links = scenario.links

        def feed(name: str) -> Feed[Any] | None:
            config = getattr(links, name)
            return None if config.perfect else Feed(config, link_rng(scenario.seed, name),
                                                     scenario.ugv.setpoint_timeout)

        self.planner = PlannerLinks(scenario)
        self.tracks, self.telemetry = self.planner.tracks, self.planner.telemetry
        self.command: Feed[VelocityCommand] | None = feed("command")

    def plan_inputs(self, tracks: TrackList, ugv: VehicleState, t: float
                    ) -> tuple[TrackList | None, VehicleState | None, str]:
        """What the planner has at ``t`` (protocol.links.PlannerLinks, as the process)."""
        return self.planner.plan_inputs(tracks, ugv, t)

    def deliver_command(self, command: VelocityCommand) -> VelocityCommand | None:
        """The setpoint that reaches the autopilot this frame, None when no newer one did."""
        if self.command is None:
            return command
        held = self.command.newest
        newest = self.command.step(command, command.t, command.t)
        return None if newest is None or newest is held else newest[1]

    def counts(self) -> dict[str, int]:
        """``links_<name>_<lost|late|reordered>`` (lost includes queue overflow)."""
        out: dict[str, int] = {}
        for name in LINK_NAMES[:3]:
            feed = getattr(self, name)
            c = feed.summary() if feed is not None else {}
            out[f"links_{name}_lost"] = c.get("lost", 0) + c.get("overflow", 0)
            out[f"links_{name}_late"] = c.get("late", 0)
            out[f"links_{name}_reordered"] = c.get("reordered", 0)
        return out


def failsafe_stop(tick: int, t: float) -> tuple[VelocityCommand, PlanState]:
    """The planner's stop command and its plan record (case -1), as the process sends."""
    return VelocityCommand(tick, t, 0.0, 0.0), PlanState(tick, t, 0, case=-1)
