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

How each vehicle runs as its own process (its keys, MAVLink ids, process name) is
protocol.fleet_processes.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from protocol.errors import ProtocolError, ScenarioError
from protocol.keys import check_vehicle_id

if TYPE_CHECKING:
    from protocol.scenario import Scenario

__all__ = ["MAX_VEHICLES", "FleetConfig", "FleetUav", "FleetUgv", "check_fleet", "follows",
           "is_fleet", "lift_fleet", "serving", "uav_ids", "uav_scenarios", "ugv_ids",
           "ugv_scenarios"]

Point = tuple[float, float]
SINGLE_UGV, SINGLE_UAV = "ugv", "uav"
"""Ids of the one UGV (or UAV) a fleet file gives no array for: the single table's."""
MAX_VEHICLES = 50
"""UGVs (and drones) a fleet may have: their MAVLink system ids stay within 1..150
(protocol.fleet_processes)."""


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


def uav_ids(scenario: Scenario) -> tuple[str, ...]:
    """The fleet's drone ids in order (``("uav",)`` without ``[[uavs]]``)."""
    return tuple(u.id for u in _uav_entries(scenario))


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

