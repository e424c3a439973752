"""A fleet's Foxglove channels: one channel set per vehicle, named by its id.

A fleet (protocol.fleet) puts each vehicle on its own keys (protocol.keys), and
``world/truth`` carries only the first UGV and drone in its ``ugv``/``uav`` fields, so
each vehicle's channels come from its own keys: ``/ugv/<id>/pose`` from its
autopilot's LOCAL_POSITION_NED and ATTITUDE (``ugv/<id>/mavlink/telemetry``; no
``/ugv/<id>/path``: a trail re-sent every frame per vehicle costs the recorder too much, and
Foxglove's 3D panel keeps a pose topic's history itself),
``/ugv/<id>/plan`` and ``/ugv/<id>/plan/scene`` from its planner (``ugv/<id>/plan``),
``/ugv/<id>/tracks`` from its fuser when several drones serve it, ``/ugv/<id>/events``
from ``world/events/<id>``; ``/uav/<id>/pose``, ``/uav/<id>/footprint`` (its sensor's
footprint at that pose) and ``/uav/<id>/tracks`` per drone. The messages are the ones a
one-vehicle run's channels carry (compose.record.foxglove_channels), on per-vehicle names.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from foxglove.messages import PoseInFrame, SceneUpdate

from compose.record.foxglove_channels import (
    NED,
    TOPICS,
    FoxgloveConverter,
    Out,
    Topic,
    _pose,
    _stamp,
    sim_ns,
)
from protocol.errors import ProtocolError
from protocol.fleet import serving, uav_ids, uav_scenarios, ugv_ids, ugv_scenarios
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkParser
from protocol.messages import PlanState, TrackList, VehicleState, WorldEvent
from protocol.scenario import Scenario

__all__ = ["FleetChannels", "Route", "fleet_kinds", "fleet_routes"]

_POSE_TOPIC = Topic("/ugv/pose", "protobuf", PoseInFrame.get_schema().name,
                    PoseInFrame.get_schema().encoding, bytes(PoseInFrame.get_schema().data))
_KINDS = {"plan": "plan_state", "tracks": "track_list", "fused": "track_list",
          "events": "world_event"}
"""Route kind -> the msgpack message kind of its key."""


@dataclass(frozen=True, slots=True)
class Route:
    """What a fleet key carries (``kind``) and for which vehicle (``vehicle``, its id)."""

    kind: str
    vehicle: str
    index: int
    """The vehicle's place in ``[[ugvs]]`` or ``[[uavs]]``."""


def fleet_routes(scenario: Scenario, keys: RunKeys) -> dict[str, Route]:
    """Every per-vehicle key of the fleet that has Foxglove channels -> its route."""
    out: dict[str, Route] = {}
    for i, (u, drones) in enumerate(zip(ugv_ids(scenario), serving(scenario), strict=True)):
        own = keys.of_vehicles(u)
        out[own.ugv_telemetry] = Route("ugv_pose", u, i)
        out[own.ugv_plan] = Route("plan", u, i)
        out[keys.vehicle_events(u)] = Route("events", u, i)
        if len(drones) > 1:
            out[own.ugv_tracks] = Route("fused", u, i)
    for j, d in enumerate(uav_ids(scenario)):
        own = keys.of_vehicles("", d)
        out[own.uav_mavlink] = Route("uav_pose", d, j)
        out[own.uav_tracks] = Route("tracks", d, j)
    return out


def fleet_kinds(scenario: Scenario, keys: RunKeys) -> dict[str, str]:
    """Key -> msgpack message kind of every per-vehicle key (the recorder decodes them)."""
    return {k: _KINDS[r.kind] for k, r in fleet_routes(scenario, keys).items()
            if r.kind in _KINDS}


def _vehicle_topic(base: str, group: str, vehicle: str) -> str:
    """``/ugv/plan`` -> ``/ugv/<id>/plan``; ``/world/events`` -> ``/ugv/<id>/events``."""
    tail = base.split("/", 2)[2]
    return f"/{group}/{vehicle}/{tail}"


@dataclass(slots=True)
class FleetChannels:
    """Turns a fleet's per-vehicle samples into Foxglove messages on per-vehicle topics."""

    scenario: Scenario
    keys: RunKeys
    routes: dict[str, Route] = field(init=False)
    topics: dict[str, Topic] = field(init=False, default_factory=dict)
    """Every per-vehicle topic written so far (what a sink registers)."""
    _views: dict[tuple[str, str], FoxgloveConverter] = field(init=False, default_factory=dict)
    _yaw: dict[str, float] = field(init=False, default_factory=dict)
    _parser: MavlinkParser = field(init=False, default_factory=MavlinkParser)

    def __post_init__(self) -> None:
        self.routes = fleet_routes(self.scenario, self.keys)

    def convert(self, key: str, payload: bytes, message: Any | None) -> list[Out] | None:
        """The Foxglove messages of one sample; None when ``key`` is no vehicle's."""
        route = self.routes.get(key)
        if route is None:
            return None
        if route.kind in ("ugv_pose", "uav_pose"):
            return self._pose(route, payload)
        if message is None:
            return []
        group = "uav" if route.kind == "tracks" else "ugv"
        view = self._view(group, route)
        if not isinstance(message, (TrackList, PlanState, WorldEvent)):
            return []
        return [self._rename(o, group, route.vehicle) for o in view.convert(message)]

    def _view(self, group: str, route: Route) -> FoxgloveConverter:
        """A one-vehicle converter per vehicle: it keeps the vehicle's last tracks."""
        view = self._views.get((group, route.vehicle))
        if view is None:
            each = (uav_scenarios if group == "uav" else ugv_scenarios)(self.scenario)
            view = self._views[group, route.vehicle] = FoxgloveConverter(each[route.index])
        return view

    def _rename(self, out: Out, group: str, vehicle: str) -> Out:
        name = _vehicle_topic(out.topic, group, vehicle)
        return self._out(name, TOPICS[out.topic], out.data, out.log_time)

    def _pose(self, route: Route, payload: bytes) -> list[Out]:
        """The vehicle's pose (and path, or footprint) from its MAVLink frames."""
        try:
            frames = self._parser.parse(payload)
        except ProtocolError:
            return []
        group = "uav" if route.kind == "uav_pose" else "ugv"
        name = f"/{group}/{route.vehicle}"
        for f in frames:
            if f.get_type() == "ATTITUDE":
                self._yaw[name] = float(f.yaw)
        outs: list[Out] = []
        for f in frames:
            if f.get_type() == "LOCAL_POSITION_NED":
                state = VehicleState(float(f.x), float(f.y), float(f.z), float(f.vx),
                                     float(f.vy), float(f.vz), self._yaw.get(name, 0.0))
                outs += self._pose_outs(group, route, state, f.time_boot_ms / 1000)
        return outs

    def _pose_outs(self, group: str, route: Route, state: VehicleState, t: float
                   ) -> list[Out]:
        name, ns = f"/{group}/{route.vehicle}", sim_ns(t)
        pose = _pose(state.x, state.y, state.z, state.yaw)
        outs = [self._out(f"{name}/pose", _POSE_TOPIC, PoseInFrame(
            timestamp=_stamp(t), frame_id=NED, pose=pose).encode(), ns)]
        if group == "uav":
            view = self._view("uav", route)
            entity = view.footprint_entity(state, _stamp(t))
            outs.append(self._out(f"{name}/footprint", TOPICS["/uav/tracks"],
                                  SceneUpdate(entities=[entity]).encode(), ns))
        return outs

    def _out(self, name: str, like: Topic, data: bytes, ns: int) -> Out:
        if name not in self.topics:
            self.topics[name] = dataclasses.replace(like, name=name)
        return Out(name, data, ns)

