"""Finding and building planner plug-ins by name (docs/planners.md).

A plug-in is a class with ``plan(tracks, ugv, tick, t) -> (VelocityCommand, PlanState)``
(the :class:`~ugv_planner.planner.Planner` protocol), built from the scenario and its own
settings: ``cls.from_scenario(scenario, params)`` if it defines it, else
``cls(scenario, params)``. Its settings are the frozen dataclass ``cls.Params`` (none if it
has no ``Params``), filled from ``[planner.params]`` with the scenario's checks, so a bad
key is named ``planner.params.<key>``; a ``Params.check_scenario(scenario)`` method, if
there is one, checks them against the rest of the scenario, and ``Params.MOVED`` maps
retired keys to their new home. ``planner.name`` is found, in this order, as a
built-in short name, as ``"package.module:Class"``, or in the entry point group
``uav_ugv_cosim.planners``. Every failure is one :class:`ScenarioError` line naming it.

What a plug-in is, beyond the protocol, it declares in ``capabilities`` (a frozenset of
:class:`~ugv_planner.planner.Capability`, none if absent): a PRIVILEGED one (the oracle,
which sees the future of the world) is built only where the caller allows it, the
in-process runner and sweeps, never the ``ugv-planner`` process.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

from protocol.errors import ScenarioError
from protocol.plugins import check_params, find_plugin
from protocol.scenario import Scenario, build_table
from protocol.terrain import TerrainMap
from ugv_planner.global_path import planned_scenario
from ugv_planner.planner import Capability, Planner

__all__ = ["BUILTIN", "ENTRY_POINT_GROUP", "capabilities_of", "find_planner", "make_planner",
           "make_planner_on", "planner_params", "resolved_params"]

ENTRY_POINT_GROUP = "uav_ugv_cosim.planners"
BUILTIN = {
    "paper": "ugv_planner.planner:PaperPlanner",
    "straight": "ugv_planner.planner:StraightPlanner",
    "vo": "ugv_planner.vo:VelocityObstaclePlanner",
    "orca": "ugv_planner.orca:OrcaPlanner",
    "sampling": "ugv_planner.sampling:SamplingPlanner",
}
"""Built-in short names and where their classes live (imported on lookup only)."""


def find_planner(name: str) -> type[Any]:
    """The plug-in class called ``name``, checked against the protocol."""
    where = f"planner.name: {name!r}"
    cls = find_plugin(name, kind="planner", where=where, group=ENTRY_POINT_GROUP,
                      builtin=BUILTIN)
    _check_protocol(cls, where)
    found_cls: type[Any] = cls
    return found_cls


def _check_protocol(cls: Any, where: str) -> None:
    if not inspect.isclass(cls):
        raise ScenarioError(f"{where}: not a class, so not a planner plug-in")
    if not callable(getattr(cls, "plan", None)):
        raise ScenarioError(f"{where}: {cls.__qualname__} does not follow the Planner "
                            "protocol: no plan(tracks, ugv, tick, t) method")
    check_params(cls, where)
    declared: object = getattr(cls, "capabilities", frozenset())
    if not (isinstance(declared, frozenset)
            and all(isinstance(c, Capability) for c in declared)):
        raise ScenarioError(f"{where}: {cls.__qualname__}.capabilities must be a frozenset of "
                            f"ugv_planner.Capability, got {declared!r}")


def capabilities_of(cls: type[Any]) -> frozenset[Capability]:
    """What the plug-in class declares it is (none when it declares nothing)."""
    declared: frozenset[Capability] = getattr(cls, "capabilities", frozenset())
    return declared


def planner_params(cls: type[Any], scenario: Scenario) -> Any:
    """``[planner.params]`` as ``cls.Params``, checked; errors name ``planner.params.<key>``."""
    raw = scenario.planner.params
    params_cls = getattr(cls, "Params", None)
    if params_cls is None:
        if raw:
            key = next(iter(raw))
            raise ScenarioError(f"planner.params.{key}: unknown key (planner "
                                f"{scenario.planner.name!r} takes no params)")
        return None
    moved = {f"planner.params.{old}": f"planner.params.{new}"
             for old, new in getattr(params_cls, "MOVED", {}).items()}
    try:
        params = build_table(params_cls, raw, "planner.params", moved)
        check = getattr(params, "check_scenario", None)
        if check is not None:
            check(scenario)
    except (ValueError, TypeError) as exc:  # the plug-in's own range checks
        raise ScenarioError(f"planner.params.{exc}") from None
    return params


def resolved_params(scenario: Scenario) -> dict[str, Any]:
    """``[planner.params]`` as the named planner reads it, every default filled in, as plain
    data (nested tables as dicts): what a tuner or a listing shows as the current value."""
    params = planner_params(find_planner(scenario.planner.name), scenario)
    return {} if params is None else dataclasses.asdict(params)


def make_planner(scenario: Scenario, privileged: bool = False) -> Planner:
    """The planner named by ``scenario.planner.name``, built with its checked params.

    ``privileged`` allows plug-ins that see more than the tracks (the oracle); only the
    in-process runner passes it.
    """
    cls = find_planner(scenario.planner.name)
    if Capability.PRIVILEGED in capabilities_of(cls) and not privileged:
        raise ScenarioError(f"planner.name: {scenario.planner.name!r} sees the future of the "
                            "world: it runs only in-process (cosim run --inprocess, "
                            "cosim sweep), not in the ugv-planner process")
    params = planner_params(cls, scenario)
    factory = getattr(cls, "from_scenario", None)
    planner: Planner = factory(scenario, params) if factory is not None else cls(scenario, params)
    return planner


def make_planner_on(scenario: Scenario, terrain: TerrainMap,
                    privileged: bool = False) -> Planner:
    """:func:`make_planner` on the map ``terrain``: over the global path when
    ``global_path.enabled`` (raises ``NoGlobalPath``), and told the map if the plug-in
    declares ``Capability.TERRAIN``; a map without items leaves the planner as it was."""
    planned = planned_scenario(scenario, terrain)
    if Capability.PRIVILEGED in capabilities_of(find_planner(scenario.planner.name)):
        # it sees the world as it is: the waypoints the world judges (and its obstacles
        # keep out of), not the global path's
        planned = scenario
    planner = make_planner(planned, privileged)
    if Capability.TERRAIN in capabilities_of(type(planner)) and terrain.items:
        planner.see_terrain(terrain)  # type: ignore[attr-defined]
    return planner
