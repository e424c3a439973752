"""Key expressions of one run: every ``cosim/<run>/...`` key is built here and only here.

Putting every key under the run's namespace is what lets two runs share a host (or a
router) without seeing each other.

In a fleet (protocol.fleet) each vehicle's keys carry its id: :meth:`RunKeys.of_vehicles`
gives the keys one UGV's processes use (``ugv/<id>/mavlink/command``, ``ugv/<id>/plan``,
``ugv/<id>/tracks``, ...) and the drone's whose tracks it reads (``uav/<id>/tracks``,
``uav/<id>/mavlink``, ``uav/<id>/map``, ...). The world's keys (``world/truth``,
``world/scenario``, ...) stay shared. Without vehicle ids (a one-vehicle scenario) every
key is exactly the one it always was.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from protocol.errors import ProtocolError

__all__ = ["ROOT", "RunKeys", "check_vehicle_id"]

ROOT = "cosim"
_RUN_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")
_NODE_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")
_VEHICLE_ID = re.compile(r"[A-Za-z0-9_-]{1,32}")


def check_vehicle_id(vehicle: str) -> str:
    """``vehicle`` as a key chunk: 1-32 letters, digits, '_' or '-' (ProtocolError else)."""
    if not _VEHICLE_ID.fullmatch(vehicle):
        raise ProtocolError(f"vehicle id: {vehicle!r} must be 1-32 characters of letters, "
                            "digits, '_' or '-' (it becomes a key chunk)")
    return vehicle


@dataclass(frozen=True, slots=True)
class RunKeys:
    """Keys of run ``run``; the run name must be a single key chunk without wildcards."""

    run: str
    ugv: str = ""
    """The fleet UGV whose keys these are (``ugv/<id>/...``); empty: the one UGV."""
    uav: str = ""
    """The fleet drone whose keys these are (``uav/<id>/...``); empty: the one UAV."""

    def __post_init__(self) -> None:
        if not _RUN_NAME.fullmatch(self.run):
            raise ProtocolError(f"run: {self.run!r} must be 1-64 characters of "
                                "letters, digits, '_' or '-' (it becomes a key chunk)")
        for vehicle in (self.ugv, self.uav):
            if vehicle:
                check_vehicle_id(vehicle)

    def of_vehicles(self, ugv: str = "", uav: str = "") -> RunKeys:
        """The keys of fleet UGV ``ugv`` and drone ``uav`` in the same run."""
        return RunKeys(self.run, ugv, uav)

    @property
    def _ugv(self) -> str:
        return f"{self.prefix}/ugv/{self.ugv}" if self.ugv else f"{self.prefix}/ugv"

    @property
    def _uav(self) -> str:
        return f"{self.prefix}/uav/{self.uav}" if self.uav else f"{self.prefix}/uav"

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
        return f"{self._uav}/tracks"

    @property
    def ugv_tracks(self) -> str:
        """The robot's own track list (onboard or fused, ``uav-observer --platform ugv``):
        what the planner reads when ``onboard.platforms`` is not ``drone``."""
        return f"{self._ugv}/tracks"

    def planner_tracks(self, platforms: str) -> str:
        """The track list the planner reads: the robot's own unless ``platforms`` is
        ``drone`` (protocol.scenario.OnboardConfig.platforms)."""
        return self.uav_tracks if platforms == "drone" else self.ugv_tracks

    @property
    def uav_map(self) -> str:
        """The drone's occupancy grid (protocol.maps.OccupancyMap), on each new version."""
        return f"{self._uav}/map"

    @property
    def uav_density(self) -> str:
        """The drone's density estimate (protocol.maps.DensityEstimate)."""
        return f"{self._uav}/density"

    @property
    def uav_detections(self) -> str:
        """Map-frame detections of a real detector (:class:`~protocol.messages.Detections`)."""
        return f"{self._uav}/detections"

    @property
    def uav_mavlink(self) -> str:
        return f"{self._uav}/mavlink"

    @property
    def ugv_telemetry(self) -> str:
        return f"{self._ugv}/mavlink/telemetry"

    @property
    def ugv_command(self) -> str:
        return f"{self._ugv}/mavlink/command"

    @property
    def ugv_plan(self) -> str:
        return f"{self._ugv}/plan"

    def vehicle_events(self, ugv: str) -> str:
        """A fleet's per-vehicle events (``world/events/<ugv id>``; subscribe to
        :attr:`fleet_events` for all of them); ``world/events`` then carries the fleet's
        one final event."""
        return f"{self.world_events}/{check_vehicle_id(ugv)}"

    @property
    def fleet_events(self) -> str:
        return f"{self.world_events}/*"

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
