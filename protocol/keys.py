"""Key expressions of one run: every ``cosim/<run>/...`` key is built here and only here.

Putting every key under the run's namespace is what lets two runs share a host (or a
router) without seeing each other.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from protocol.errors import ProtocolError

__all__ = ["ROOT", "RunKeys"]

ROOT = "cosim"
_RUN_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")
_NODE_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")


@dataclass(frozen=True, slots=True)
class RunKeys:
    """Keys of run ``run``; the run name must be a single key chunk without wildcards."""

    run: str

    def __post_init__(self) -> None:
        if not _RUN_NAME.fullmatch(self.run):
            raise ProtocolError(f"run: {self.run!r} must be 1-64 characters of "
                                "letters, digits, '_' or '-' (it becomes a key chunk)")

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.run}"

    @property
    def all(self) -> str:
        """Everything of this run (for recorders)."""
        return f"{self.prefix}/**"

    @property
    def world_truth(self) -> str:
        return f"{self.prefix}/world/truth"

    @property
    def world_events(self) -> str:
        return f"{self.prefix}/world/events"

    @property
    def world_scenario(self) -> str:
        return f"{self.prefix}/world/scenario"

    @property
    def world_terrain(self) -> str:
        """Queryable: the static map (protocol.terrain.TerrainMap) world_sim serves."""
        return f"{self.prefix}/world/terrain"

    @property
    def uav_tracks(self) -> str:
        return f"{self.prefix}/uav/tracks"

    @property
    def ugv_tracks(self) -> str:
        """The robot's own track list (onboard or fused, ``uav-observer --platform ugv``):
        what the planner reads when ``onboard.platforms`` is not ``drone``."""
        return f"{self.prefix}/ugv/tracks"

    def planner_tracks(self, platforms: str) -> str:
        """The track list the planner reads: the robot's own unless ``platforms`` is
        ``drone`` (protocol.scenario.OnboardConfig.platforms)."""
        return self.uav_tracks if platforms == "drone" else self.ugv_tracks

    @property
    def uav_map(self) -> str:
        """The drone's occupancy grid (protocol.maps.OccupancyMap), on each new version."""
        return f"{self.prefix}/uav/map"

    @property
    def uav_density(self) -> str:
        """The drone's density estimate (protocol.maps.DensityEstimate)."""
        return f"{self.prefix}/uav/density"

    @property
    def uav_detections(self) -> str:
        """Map-frame detections of a real detector (:class:`~protocol.messages.Detections`)."""
        return f"{self.prefix}/uav/detections"

    @property
    def uav_mavlink(self) -> str:
        return f"{self.prefix}/uav/mavlink"

    @property
    def ugv_telemetry(self) -> str:
        return f"{self.prefix}/ugv/mavlink/telemetry"

    @property
    def ugv_command(self) -> str:
        return f"{self.prefix}/ugv/mavlink/command"

    @property
    def ugv_plan(self) -> str:
        return f"{self.prefix}/ugv/plan"

    def message_kinds(self) -> dict[str, str]:
        """Key -> message kind (a name of :data:`protocol.codec.MESSAGE_KINDS`) of every
        msgpack key: what a recorder, a viewer or a collector decodes each key as."""
        return {self.world_truth: "world_truth", self.world_events: "world_event",
                self.uav_tracks: "track_list", self.ugv_plan: "plan_state"}

    @property
    def alive_all(self) -> str:
        return f"{self.prefix}/alive/*"

    def alive(self, node: str) -> str:
        """Liveliness token key of process ``node`` (world_sim, uav_observer, ...)."""
        if not _NODE_NAME.fullmatch(node):
            raise ProtocolError(f"node: {node!r} must be letters, digits, '_' or '-'")
        return f"{self.prefix}/alive/{node}"
