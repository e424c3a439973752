"""A fleet in one scenario: N UGVs (``[[ugvs]]``) and M helper drones (``[[uavs]]``).

A fleet file stays short: each vehicle states only what differs from the single
``[ugv]``, ``[planner]``, ``[uav]`` and ``[sensor]`` tables, which give every vehicle's
defaults. A UGV entry holds ``id``, ``start``, ``waypoints`` (or one ``goal``), any other
``[ugv]`` key (``model = "rover"``) and a ``[ugvs.planner]`` table; a UAV entry holds
``id``, ``mode`` (``follow = "<ugv id>"`` implies ``mode = "follow"``), ``serves`` (the
UGV ids whose planners read its tracks: the followed UGV, or every UGV, by default), any
other ``[uav]`` key and a ``[uavs.sensor]`` table.

Each vehicle resolves to a one-vehicle :class:`~protocol.scenario.Scenario`
(:func:`ugv_scenarios`, :func:`uav_scenarios`), checked as any scenario is, so a planner
or a sensor is built for a fleet vehicle exactly as for the paper's one. A scenario with
neither array is not a fleet (:func:`is_fleet`) and loads to exactly the objects it
always did: ``to_dict`` leaves the empty ``fleet`` table out.

As processes (docs/guide/fleet.md) each vehicle has its own keys (protocol.keys,
:func:`vehicle_keys`), its own process name (:func:`node_name`) and its own MAVLink system
id: UGV ``i`` (0-based, in ``[[ugvs]]`` order) is system ``2 i + 1``, drone ``j`` is system
``2 j + 2`` (:func:`ugv_system`, :func:`uav_system`), so the first of each keeps the
one-vehicle ids (1 and 2) and no two vehicles share one; UGV ``i``'s planner speaks as
system ``101 + i`` (:func:`planner_system`), so each autopilot can tell its own planner
from another UGV's (world_sim.shell.authority counts the others' frames as forged).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from protocol.errors import ProtocolError, ScenarioError
from protocol.keys import RunKeys, check_vehicle_id
from protocol.messages import Track, TrackList, VehicleState

if TYPE_CHECKING:
    from protocol.scenario import Scenario

__all__ = ["MAX_VEHICLES", "ROBOT_ID_BASE", "FleetConfig", "FleetUav", "FleetUgv", "UgvSeat",
           "check_fleet", "follows", "is_fleet", "lift_fleet", "node_name", "own_view",
           "planner_system", "planner_tracks_key", "refuse_processes", "serving", "uav_ids",
           "uav_scenarios", "uav_system", "ugv_ids", "ugv_scenarios", "ugv_seat", "ugv_system",
           "vehicle_keys", "vehicle_processes"]

Point = tuple[float, float]
SINGLE_UGV, SINGLE_UAV = "ugv", "uav"
"""Ids of the one UGV (or UAV) a fleet file gives no array for: the single table's."""
MAX_VEHICLES = 50
"""UGVs (and drones) a fleet may have: the vehicles' MAVLink system ids stay within
1..100, their planners' within 101..150."""
ROBOT_ID_BASE = 2_000_000
"""Track ids of the other robots' shared states under ``fleet.robots_known``."""
_KNOWN_COVARIANCE = tuple(float(i % 5 == 0) * 1e-4 for i in range(16))
"""A shared state's covariance (x, y, vx, vy): telemetry is near exact."""


@dataclass(frozen=True, slots=True)
class FleetUgv:
    """One ground robot of the fleet: what differs from ``[ugv]`` and ``[planner]``."""

    id: str
    waypoints: tuple[Point, ...] = ()
    """Its global path after its start; the last one is its goal."""
    ugv: dict[str, Any] = field(default_factory=dict)
    """``[ugv]`` keys of this robot (``start``, ``model``, ...), over the ``[ugv]`` table."""
    planner: dict[str, Any] = field(default_factory=dict)
    """``[planner]`` keys of this robot; ``params`` merge over ``[planner.params]`` unless
    it names another planner (whose knobs those are not)."""


@dataclass(frozen=True, slots=True)
class FleetUav:
    """One helper drone of the fleet: what differs from ``[uav]`` and ``[sensor]``."""

    id: str
    follow: str = ""
    """The UGV it follows in ``mode = "follow"``."""
    serves: tuple[str, ...] = ()
    """UGV ids whose planners read its tracks; empty: the followed UGV, else every UGV."""
    uav: dict[str, Any] = field(default_factory=dict)
    sensor: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class FleetConfig:
    """The vehicles of a fleet and how they see each other."""

    ugvs: tuple[FleetUgv, ...] = ()
    """The ``[[ugvs]]`` entries, written at the top level of the file (docs/guide/fleet.md):
    ``id``, ``start``, ``waypoints`` or ``goal``, any ``[ugv]`` key, ``[ugvs.planner]``."""
    uavs: tuple[FleetUav, ...] = ()
    """The ``[[uavs]]`` entries, at the top level: ``id``, ``mode``, ``follow``,
    ``serves``, any ``[uav]`` key, ``[uavs.sensor]``."""
    robots_known: bool = False
    """Each planner also reads the other UGVs' states (their telemetry, labelled as robots)
    instead of only the drones' unlabelled tracks of them."""
    start_clearance: float = 0.5
    """Minimum gap (m) between two UGV bodies at their starts."""


def is_fleet(scenario: Scenario) -> bool:
    """Whether ``scenario`` has ``[[ugvs]]`` or ``[[uavs]]`` (else it is one-vehicle)."""
    return bool(scenario.fleet.ugvs or scenario.fleet.uavs)


def refuse_processes(scenario: Scenario) -> None:
    """What a fleet as processes does not run yet, refused in one line naming the key
    and what to run instead (the in-process runner runs it)."""
    if not is_fleet(scenario):
        return
    instead = "run it in-process (`cosim run --inprocess`, `cosim sweep`; docs/guide/fleet.md)"
    _require(scenario.timing.mode == "lockstep", "timing.mode", scenario.timing.mode,
             f"is not built for a fleet as processes yet (lockstep is): {instead}")
    _require(not scenario.fleet.robots_known, "fleet.robots_known", True,
             f"is not built for a fleet as processes yet: {instead}")


# ---------------------------------------------------------------- as processes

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


def uav_ids(scenario: Scenario) -> tuple[str, ...]:
    """The fleet's drone ids in order (``("uav",)`` without ``[[uavs]]``)."""
    return tuple(u.id for u in _uav_entries(scenario))


def vehicle_keys(scenario: Scenario, keys: RunKeys, ugv: str = "", uav: str = "") -> RunKeys:
    """The keys of UGV ``ugv`` (with the first drone serving it) or of drone ``uav``;
    ProtocolError naming the id when the fleet has no such vehicle."""
    if ugv:
        ids = ugv_ids(scenario)
        if ugv not in ids:
            raise ProtocolError(f"--vehicle: {ugv!r} is not a UGV of {scenario.name!r} "
                                f"({', '.join(ids)})")
        drones = uav_ids(scenario)
        return keys.of_vehicles(ugv, drones[_serving_ids(scenario, ugv)[0]])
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
    several = len(_serving_ids(scenario, keys.ugv)) > 1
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


# ---------------------------------------------------------------- loading

def lift_fleet(data: Mapping[str, Any]) -> Mapping[str, Any]:
    """Move top-level ``ugvs``/``uavs`` arrays into ``fleet`` and split each entry's flat
    keys into its ``ugv``/``uav`` table; unknown keys are refused naming them."""
    if not any(k in data for k in ("ugvs", "uavs")):
        return data
    from protocol.scenario import UavConfig, UgvConfig

    out = dict(data)
    fleet = dict(out.get("fleet") or {})
    for name, cls, body, table in (("ugvs", UgvConfig, "ugv", "planner"),
                                   ("uavs", UavConfig, "uav", "sensor")):
        if name in out:
            entries = out.pop(name)
            if not isinstance(entries, list):
                raise ScenarioError(f"{name}: expected an array of tables ([[{name}]])")
            fleet[name] = [_split(e, f"{name}[{i}]", cls, body, table)
                           for i, e in enumerate(entries)]
    out["fleet"] = fleet
    return out


def _split(entry: Any, path: str, cls: type[Any], body: str, table: str) -> dict[str, Any]:
    if not isinstance(entry, Mapping):
        raise ScenarioError(f"{path}: expected a table, got {entry!r}")
    own = {"ugv": ("id", "waypoints", "goal", "ugv", "planner"),
           "uav": ("id", "follow", "serves", "uav", "sensor")}[body]
    body_keys = list(cls.__dataclass_fields__)
    out: dict[str, Any] = {body: dict(entry.get(body) or {})}
    for key, value in entry.items():
        if key in body_keys:
            out[body][key] = value
        elif key == "goal":
            if "waypoints" in entry:
                raise ScenarioError(f"{path}.goal: give waypoints or goal, not both")
            out["waypoints"] = [value]
        elif key in own:
            out.setdefault(key, value)
        else:
            close = difflib.get_close_matches(key, [*own, *body_keys], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(f"{path}.{key}: unknown key{hint}")
    if body == "uav" and out.get("follow") and "mode" not in out[body]:
        out[body]["mode"] = "follow"
    out.setdefault(table, {})
    return out


# ---------------------------------------------------------------- resolving

def ugv_ids(scenario: Scenario) -> tuple[str, ...]:
    """The fleet's UGV ids in order (``("ugv",)`` without ``[[ugvs]]``)."""
    return tuple(u.id for u in scenario.fleet.ugvs) or (SINGLE_UGV,)


def _uav_entries(scenario: Scenario) -> tuple[FleetUav, ...]:
    return scenario.fleet.uavs or (FleetUav(SINGLE_UAV),)


def serving(scenario: Scenario) -> tuple[tuple[int, ...], ...]:
    """Per UGV, the indices of the drones that serve it (whose tracks its planner reads)."""
    return tuple(tuple(_serving_ids(scenario, i)) for i in ugv_ids(scenario))


def follows(scenario: Scenario) -> tuple[int, ...]:
    """Per drone, the index of the UGV it follows (0 when it does not follow)."""
    ids = ugv_ids(scenario)
    return tuple(ids.index(u.follow) if u.follow in ids else 0 for u in _uav_entries(scenario))


def ugv_scenarios(scenario: Scenario) -> tuple[Scenario, ...]:
    """Each UGV as a one-vehicle scenario: its body, path and planner over the defaults,
    with the sensor of the first drone that serves it."""
    if not scenario.fleet.ugvs:
        return (_single(scenario, {}),)
    drones = uav_scenarios(scenario)
    out = []
    for i, u in enumerate(scenario.fleet.ugvs):
        first = next(iter(_serving_ids(scenario, u.id)), 0)
        out.append(_resolve(scenario, f"ugvs[{i}]", {
            "ugv": {**_plain_of(scenario.ugv), **u.ugv},
            "planner": _planner(_plain_of(scenario.planner), u.planner),
            "waypoints": list(u.waypoints),
            "uav": _plain_of(drones[first].uav), "sensor": _plain_of(drones[first].sensor)}))
    return tuple(out)


def uav_scenarios(scenario: Scenario) -> tuple[Scenario, ...]:
    """Each drone as a one-vehicle scenario: its body and sensor over the defaults."""
    return tuple(_resolve(scenario, f"uavs[{i}]", {
        "uav": {**_plain_of(scenario.uav), **u.uav},
        "sensor": {**_plain_of(scenario.sensor), **u.sensor}})
        for i, u in enumerate(_uav_entries(scenario)))


def _serving_ids(scenario: Scenario, ugv_id: str) -> list[int]:
    ids = ugv_ids(scenario)
    out = []
    for j, u in enumerate(_uav_entries(scenario)):
        mode = u.uav.get("mode", scenario.uav.mode)
        wanted = u.serves or ((u.follow or ids[0],) if mode == "follow" else ids)
        if ugv_id in wanted:
            out.append(j)
    return out


def _planner(base: dict[str, Any], own: dict[str, Any]) -> dict[str, Any]:
    other = "name" in own and own["name"] != base.get("name")
    params = {} if other else dict(base.get("params") or {})
    params.update(own.get("params") or {})
    return {**base, **own, "params": params}


def _plain_of(config: Any) -> dict[str, Any]:
    from protocol.scenario import to_dict

    out: dict[str, Any] = to_dict(config)
    return out


def _single(scenario: Scenario, changes: dict[str, Any]) -> Scenario:
    from dataclasses import replace

    return replace(scenario, fleet=FleetConfig(), **changes)


def _resolve(scenario: Scenario, path: str, changes: dict[str, Any]) -> Scenario:
    from protocol.scenario import from_dict, to_dict

    data = {**to_dict(_single(scenario, {})), **changes}
    try:
        return from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


# ---------------------------------------------------------------- checking

def check_fleet(scenario: Scenario) -> None:
    """Refuse a fleet that cannot run, naming the key: duplicate ids, a follow or serve of
    an unknown UGV, a UGV no drone serves, overlapping starts, a start or waypoint in the
    terrain, and settings the in-process fleet does not run yet."""
    if not is_fleet(scenario):
        return
    f = scenario.fleet
    _require(f.start_clearance >= 0, "fleet.start_clearance", f.start_clearance, "must be >= 0")
    _unique("ugvs", [u.id for u in f.ugvs])
    _unique("uavs", [u.id for u in f.uavs])
    for name, count in (("ugvs", len(f.ugvs)), ("uavs", len(f.uavs))):
        _require(count <= MAX_VEHICLES, name, count,
                 f"vehicles are more than {MAX_VEHICLES} (their MAVLink system ids)")
    ids = ugv_ids(scenario)
    for i, u in enumerate(f.uavs):
        mode = u.uav.get("mode", scenario.uav.mode)
        _require(not u.follow or u.follow in ids, f"uavs[{i}].follow", u.follow,
                 f"is not a UGV of the fleet ({', '.join(ids)})")
        _require(mode != "follow" or bool(u.follow) or len(ids) == 1, f"uavs[{i}].mode",
                 mode, 'needs follow = "<ugv id>" in a fleet of several UGVs')
        _require(not u.follow or mode == "follow", f"uavs[{i}].follow", u.follow,
                 f'needs mode = "follow", not {mode!r}')
        for k, served in enumerate(u.serves):
            _require(served in ids, f"uavs[{i}].serves[{k}]", served,
                     f"is not a UGV of the fleet ({', '.join(ids)})")
    for i, g in enumerate(f.ugvs):
        _require(bool(g.waypoints), f"ugvs[{i}]", g.id, "needs waypoints or a goal")
        _require(bool(_serving_ids(scenario, g.id)), f"ugvs[{i}]", g.id,
                 "is served by no drone (give a [[uavs]] entry serves = [...] naming it)")
    _require(scenario.onboard.platforms == "drone", "onboard.platforms",
             scenario.onboard.platforms, 'must be "drone" in a fleet (onboard sensors on '
             "fleet robots are not built yet)")
    _require(scenario.global_path.map != "drone", "global_path.map", "drone",
             "is not built for a fleet yet (the true map plans each robot's path)")
    _require(not scenario.terrain.random.place_endpoints, "terrain.random.place_endpoints",
             True, "would give every robot of the fleet the same start and goal")
    vehicles = ugv_scenarios(scenario)  # each checked as a scenario: terrain, map, planner
    uav_scenarios(scenario)
    _check_starts(vehicles, ids, f.start_clearance)


def _check_starts(vehicles: tuple[Scenario, ...], ids: tuple[str, ...], gap: float) -> None:
    for i, a in enumerate(vehicles):
        for j in range(i):
            b = vehicles[j]
            d = math.dist(a.ugv.start, b.ugv.start)
            _require(d >= a.ugv.radius + b.ugv.radius + gap, f"ugvs[{i}].start", a.ugv.start,
                     f"is {d:.3g} m from ugvs[{j}] ({ids[j]!r}); bodies need "
                     f"{a.ugv.radius + b.ugv.radius + gap:.3g} m (radii + fleet.start_clearance)")


def _unique(name: str, ids: list[str]) -> None:
    for i, vid in enumerate(ids):
        _require(bool(vid), f"{name}[{i}].id", vid, "must be a non-empty name")
        try:
            check_vehicle_id(vid)
        except ProtocolError:
            _require(False, f"{name}[{i}].id", vid, "must be 1-32 letters, digits, '_' or '-' "
                     "(it becomes a key chunk)")
        _require(vid not in ids[:i], f"{name}[{i}].id", vid,
                 f"is taken by {name}[{ids.index(vid)}]")


def _require(ok: bool, key: str, value: Any, why: str) -> None:
    if not ok:
        raise ScenarioError(f"{key}: {value!r} {why}")

