"""A fleet as processes: each vehicle's MAVLink ids, process names, keys and seat.

Every vehicle of a fleet (protocol.fleet) runs as its own process (docs/guide/fleet.md):
``ugv-planner --vehicle ID``, ``uav-observer --vehicle ID`` and, for a UGV several drones
serve, ``uav-observer --platform ugv --vehicle ID``. Each has its own keys (protocol.keys,
:func:`vehicle_keys`), its own process name and identity (:func:`node_name`) and its own
MAVLink system id: UGV ``i`` (0-based, in ``[[ugvs]]`` order) is system ``2 i + 1``, drone
``j`` is system ``2 j + 2`` (:func:`ugv_system`, :func:`uav_system`), so the first of each
keeps the one-vehicle ids (1 and 2) and no two vehicles share one; UGV ``i``'s planner
speaks as system ``101 + i`` (:func:`planner_system`), so each autopilot can tell its own
planner from another UGV's (world_sim.shell.authority counts the others' frames as forged).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from protocol.errors import CosimError, ProtocolError, ScenarioError
from protocol.fleet import is_fleet, serving, uav_ids, uav_scenarios, ugv_ids, ugv_scenarios
from protocol.keys import RunKeys
from protocol.messages import Track, TrackList, VehicleState
from protocol.scenario import Scenario

__all__ = ["ROBOT_ID_BASE", "UgvSeat", "drone_seat", "fleet_seat", "node_name", "own_view",
           "planner_system", "planner_tracks_key", "refuse_processes", "select_processes",
           "uav_system",
           "ugv_seat", "ugv_system", "vehicle_keys", "vehicle_processes"]

ROBOT_ID_BASE = 2_000_000
"""Track ids of the other robots' shared states under ``fleet.robots_known``."""
_KNOWN_COVARIANCE = tuple(float(i % 5 == 0) * 1e-4 for i in range(16))
"""A shared state's covariance (x, y, vx, vy): telemetry is near exact."""


def refuse_processes(scenario: Scenario) -> None:
    """What a fleet as processes does not run yet, refused in one line naming the key
    and what to run instead (the in-process runner runs it)."""
    if not is_fleet(scenario):
        return
    instead = "run it in-process (`cosim run --inprocess`, `cosim sweep`; docs/guide/fleet.md)"
    if scenario.timing.mode != "lockstep":
        raise ScenarioError(f"timing.mode: {scenario.timing.mode!r} is not built for a fleet "
                            f"as processes yet (lockstep is): {instead}")
    if scenario.fleet.robots_known:
        raise ScenarioError("fleet.robots_known: True is not built for a fleet as processes "
                            f"yet: {instead}")


def ugv_system(index: int) -> int:
    """MAVLink system id of fleet UGV ``index`` (0-based): 1, 3, 5, ..."""
    return 2 * index + 1


def uav_system(index: int) -> int:
    """MAVLink system id of fleet drone ``index`` (0-based): 2, 4, 6, ..."""
    return 2 * index + 2


def planner_system(index: int) -> int:
    """MAVLink system id fleet UGV ``index``'s planner sends from: 101, 102, ..."""
    return 101 + index


def node_name(base: str, vehicle: str) -> str:
    """The process name (log, liveliness token) of ``base`` serving ``vehicle``:
    ``ugv_planner-a``; ``base`` itself for a one-vehicle scenario (empty ``vehicle``)."""
    return f"{base}-{vehicle}" if vehicle else base


def vehicle_processes(scenario: Scenario) -> list[str]:
    """The process name (and, under ``--secure``, the identity) of every vehicle's
    process: one planner per UGV, one observer per drone, and the fuser of each UGV that
    several drones serve."""
    ugvs = ugv_ids(scenario)
    fusers = [node_name("ugv_observer", u) for u, s in zip(ugvs, serving(scenario),
                                                           strict=True) if len(s) > 1]
    return ([node_name("ugv_planner", u) for u in ugvs]
            + [node_name("uav_observer", d) for d in uav_ids(scenario)] + fusers)


def select_processes(scenario: Scenario, only: Sequence[str]) -> list[str]:
    """The processes (``world_sim`` and :func:`vehicle_processes`' names) of the fleet's
    parts ``only`` names, for the part of a fleet one host runs: ``world`` (world_sim),
    ``drones`` (every drone's observer), ``drone:ID``, ``ugvs`` (every UGV's planner and
    fuser) or ``ugv:ID`` (UGV ID's planner and, when several drones serve it, its fuser).
    An unknown part or id is refused in one line naming it; so is a part named twice."""
    ugvs, drones = ugv_ids(scenario), uav_ids(scenario)
    processes = vehicle_processes(scenario)
    chosen: list[str] = []
    for part in only:
        kind, _, vehicle = part.partition(":")
        if kind == "ugv" and vehicle in ugvs or kind == "ugvs" and not vehicle:
            wanted = [vehicle] if vehicle else ugvs
            names = [p for p in processes if p.partition("-")[0] != "uav_observer"
                     and p.partition("-")[2] in wanted]
        elif kind == "drone" and vehicle in drones or kind == "drones" and not vehicle:
            names = [node_name("uav_observer", d) for d in ([vehicle] if vehicle else drones)]
        elif part == "world":
            names = ["world_sim"]
        else:
            raise CosimError(f"--only: {part!r} is not a part of {scenario.name!r}: world, "
                             f"drones, drone:ID ({', '.join(drones)}), ugvs or ugv:ID "
                             f"({', '.join(ugvs)})")
        if twice := [n for n in names if n in chosen]:
            raise CosimError(f"--only: {part!r} names {twice[0]} a second time")
        chosen += names
    return chosen


def vehicle_keys(scenario: Scenario, keys: RunKeys, ugv: str = "", uav: str = "") -> RunKeys:
    """The keys of UGV ``ugv`` (with the first drone serving it) or of drone ``uav``;
    ProtocolError naming the id when the fleet has no such vehicle."""
    if ugv:
        ids = ugv_ids(scenario)
        if ugv not in ids:
            raise ProtocolError(f"--vehicle: {ugv!r} is not a UGV of {scenario.name!r} "
                                f"({', '.join(ids)})")
        drones = uav_ids(scenario)
        return keys.of_vehicles(ugv, drones[serving(scenario)[ugv_ids(scenario).index(ugv)][0]])
    if uav not in uav_ids(scenario):
        raise ProtocolError(f"--vehicle: {uav!r} is not a drone of {scenario.name!r} "
                            f"({', '.join(uav_ids(scenario))})")
    return keys.of_vehicles("", uav)


@dataclass(frozen=True, slots=True)
class UgvSeat:
    """Where fleet UGV ``id``'s processes sit: what its planner needs beyond its own
    one-vehicle scenario."""

    id: str
    index: int
    scenario: Scenario
    """The UGV as a one-vehicle scenario (:func:`ugv_scenarios`)."""
    keys: RunKeys
    """Its keys, with those of the first drone serving it (:func:`vehicle_keys`)."""
    tracks_key: str
    """The list its planner reads (:func:`planner_tracks_key`)."""
    observer: str
    """The process whose list that is: the drone's observer or the UGV's fuser."""
    node: str
    """Its planner's process name."""
    system: int
    """Its MAVLink system id (:func:`ugv_system`)."""
    planner_system: int
    """Its planner's MAVLink system id (:func:`planner_system`)."""
    touch: float
    """Centre distance (m) within which a track is its own body: ``ugv.radius +
    obstacles.radius`` (:func:`own_view`)."""


def ugv_seat(scenario: Scenario, keys: RunKeys, ugv: str) -> UgvSeat:
    """Fleet UGV ``ugv``'s seat; ProtocolError naming it when the fleet has none."""
    own = vehicle_keys(scenario, keys, ugv=ugv)
    i = ugv_ids(scenario).index(ugv)
    vehicle = ugv_scenarios(scenario)[i]
    tracks = planner_tracks_key(scenario, own)
    observer = (node_name("ugv_observer", ugv) if tracks == own.ugv_tracks
                else node_name("uav_observer", own.uav))
    return UgvSeat(ugv, i, vehicle, own, tracks, observer, node_name("ugv_planner", ugv),
                   ugv_system(i), planner_system(i),
                   vehicle.ugv.radius + scenario.obstacles.radius)


def planner_tracks_key(scenario: Scenario, keys: RunKeys) -> str:
    """What fleet UGV ``keys.ugv``'s planner reads: its one drone's list, or the list
    fused from its several drones' (``ugv/<id>/tracks``, ``uav-observer --platform ugv
    --vehicle ID``)."""
    several = len(serving(scenario)[ugv_ids(scenario).index(keys.ugv)]) > 1
    return keys.ugv_tracks if several else keys.uav_tracks


def own_view(tracks: TrackList, i: int, states: Sequence[VehicleState],
             touch: Sequence[float], radii: Sequence[float] | None = None) -> TrackList:
    """Robot ``i``'s tracks: without those of its own body (centre within ``touch[i]`` of
    ``states[i]``, where no other body can be without having hit it) and, given the
    robots' ``radii`` (``fleet.robots_known``), with the other robots' tracks replaced by
    their shared states (ids from :data:`ROBOT_ID_BASE`)."""
    me = states[i]
    robots = [(k, s) for k, s in enumerate(states) if k != i] if radii is not None else []
    keep = [k for k in tracks.tracks
            if math.hypot(k.x - me.x, k.y - me.y) >= touch[i]
            and all(math.hypot(k.x - s.x, k.y - s.y) >= touch[r] for r, s in robots)]
    shared = [Track(ROBOT_ID_BASE + r, s.x, s.y, s.vx, s.vy, _KNOWN_COVARIANCE,
                    radii[r]) for r, s in robots] if radii is not None else []
    if len(keep) == len(tracks.tracks) and not shared:
        return tracks
    return TrackList(tracks.tick, tracks.t, tracks.stamp_ns, (*keep, *shared),
                     tracks.source_tick, tracks.source_stamp_ns, tracks.source_t,
                     tracks.schema_version, tracks.blind)


def fleet_seat(scenario: Scenario, keys: RunKeys, vehicle: str) -> UgvSeat | None:
    """UGV ``vehicle``'s seat in a fleet scenario (None in a one-vehicle one): what
    ``ugv-planner --vehicle`` plans for; a fleet without ``--vehicle``, or ``--vehicle``
    without a fleet, is refused in one line."""
    if not is_fleet(scenario):
        if vehicle:
            raise CosimError(f"--vehicle: {vehicle!r} given, but {scenario.name!r} is not a "
                             "fleet scenario (it has no [[ugvs]])")
        return None
    if not vehicle:
        raise CosimError(f"--vehicle: missing: {scenario.name!r} is a fleet scenario; name "
                         f"the UGV to plan for ({', '.join(ugv_ids(scenario))})")
    refuse_processes(scenario)
    return ugv_seat(scenario, keys, vehicle)


def drone_seat(scenario: Scenario, keys: RunKeys, vehicle: str) -> tuple[Scenario, RunKeys]:
    """Drone ``vehicle``'s one-vehicle scenario and keys in a fleet scenario (the run's
    own in a one-vehicle one): what ``uav-observer --vehicle`` observes for; refused in
    one line as :func:`fleet_seat` is."""
    fleet = is_fleet(scenario)
    if fleet != bool(vehicle):
        raise CosimError(f"--vehicle: {scenario.name!r} is a fleet scenario; name the drone "
                         f"({', '.join(uav_ids(scenario))})" if fleet else
                         f"--vehicle: {vehicle!r} given, but {scenario.name!r} is not a "
                         "fleet scenario (it has no [[uavs]])")
    if not fleet:
        return scenario, keys
    refuse_processes(scenario)
    own = vehicle_keys(scenario, keys, uav=vehicle)
    return uav_scenarios(scenario)[uav_ids(scenario).index(vehicle)], own
