"""Planner plug-ins found by name: built-ins, "module:Class", entry points; one clear line
naming what is wrong; privileged plug-ins only where allowed."""

from __future__ import annotations

import sys
import types
from dataclasses import dataclass
from pathlib import Path

import pytest

from compose.cli.main import main as cosim
from protocol.errors import ScenarioError
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario, with_overrides
from ugv_planner import PaperPlanner, StraightPlanner
from ugv_planner.planner import Capability
from ugv_planner.registry import BUILTIN, capabilities_of, find_planner, make_planner

PAPER = str(Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml")


@dataclass(frozen=True, slots=True)
class _Params:
    horizon: float = 1.0

    def __post_init__(self) -> None:
        if self.horizon <= 0:
            raise ValueError(f"horizon: must be > 0, got {self.horizon}")


class _Good:
    Params = _Params

    def __init__(self, scenario: Scenario, params: _Params) -> None:
        self.params = params
        self.waypoints = scenario.waypoints

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        return VelocityCommand(tick, t, 1.0, 0.0), PlanState(tick=tick, t=t, case=0)


class _NoPlan:
    def __init__(self, scenario: Scenario, params: None) -> None: ...


class _Seer(_Good):
    capabilities = frozenset({Capability.PRIVILEGED})


class _Sniffed(_Good):
    privileged = True  # an attribute, not a declaration: ignored


class _BadDeclaration(_Good):
    capabilities = {"privileged"}


@pytest.fixture(autouse=True)
def fake_plugins(monkeypatch: pytest.MonkeyPatch) -> None:
    module = types.ModuleType("fake_plugins")
    module.Good, module.NoPlan, module.Seer = _Good, _NoPlan, _Seer  # type: ignore[attr-defined]
    module.Sniffed, module.Bad = _Sniffed, _BadDeclaration  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "fake_plugins", module)


def _named(name: str, **params: object) -> Scenario:
    return with_overrides(Scenario(), {"planner.name": name,
                                       **{f"planner.params.{k}": v for k, v in params.items()}})


def test_built_ins_by_short_name() -> None:
    assert isinstance(make_planner(_named("paper")), PaperPlanner)
    assert isinstance(make_planner(_named("straight")), StraightPlanner)


def test_module_class_path_with_typed_params() -> None:
    planner = make_planner(_named("fake_plugins:Good", horizon=2))
    assert isinstance(planner, _Good)
    assert planner.params == _Params(2.0)  # an integer in TOML is a number


@pytest.mark.parametrize(("scenario", "pattern"), [
    (_named("nosuch"), r"^planner\.name: 'nosuch': unknown planner \(known: paper, "),
    (_named("fake_plugins:NoPlan"), r"'fake_plugins:NoPlan': _NoPlan does not follow the "
                                    r"Planner protocol: no plan"),
    (_named("fake_plugins:Gone"), r"module 'fake_plugins' has no 'Gone'"),
    (_named("no_such_pkg.mod:X"), r"cannot import 'no_such_pkg.mod'"),
    (_named("fake_plugins:Good", horizn=2.0), r"^planner\.params\.horizn: unknown key "
                                              r"\(did you mean 'horizon'\?\)"),
    (_named("fake_plugins:Good", horizon="far"), r"^planner\.params\.horizon: expected a number"),
    (_named("fake_plugins:Good", horizon=-1.0), r"^planner\.params\.horizon: must be > 0"),
    (_named("straight", horizon=1.0), r"^planner\.params\.horizon: unknown key \(planner "
                                      r"'straight' takes no params\)"),
    (_named("paper", horizon=1.0), r"^planner\.params\.horizon: unknown key \(known keys: "
                                   r"critical_radius"),
    (_named("fake_plugins:Bad"), r"^planner\.name: .*capabilities must be a frozenset of "
                                 r"ugv_planner\.Capability"),
])
def test_bad_plugin_is_one_line_naming_it(scenario: Scenario, pattern: str) -> None:
    with pytest.raises(ScenarioError, match=pattern) as info:
        make_planner(scenario)
    assert "\n" not in str(info.value)


def test_privileged_plugin_only_where_allowed() -> None:
    with pytest.raises(ScenarioError, match="runs only in-process"):
        make_planner(_named("fake_plugins:Seer"))
    assert isinstance(make_planner(_named("fake_plugins:Seer"), privileged=True), _Seer)
    assert capabilities_of(_Seer) == {Capability.PRIVILEGED}
    assert capabilities_of(_Sniffed) == frozenset()
    assert isinstance(make_planner(_named("fake_plugins:Sniffed")), _Sniffed)


def test_builtins_declare_their_capabilities() -> None:
    from compose.study.oracle import OraclePlanner

    seeing = {"paper", "sampling", "orca", "vo"}  # they take the terrain map
    for name in BUILTIN:
        expected = {Capability.TERRAIN} if name in seeing else set()
        assert capabilities_of(find_planner(name)) == expected, name
    assert capabilities_of(OraclePlanner) == {Capability.PRIVILEGED, Capability.SOLVABLE,
                                              Capability.TERRAIN}


def test_find_planner_returns_the_class() -> None:
    assert find_planner("fake_plugins:Good") is _Good


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_cli_bad_name_is_exit_2_and_one_line(command: str, tmp_path: object,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    extra = ["--inprocess"] if command == "run" else ["--trials", "1", "--out", str(tmp_path)]
    code = cosim([command, PAPER, "--set", "planner.name=nosuch",
                  *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1
    assert "planner.name: 'nosuch': unknown planner" in err


def test_privileged_plugin_is_built_on_the_worlds_waypoints_not_the_global_path() -> None:
    from protocol.scenario import load_scenario
    from ugv_planner.registry import make_planner_on
    from world_sim import World

    forest = load_scenario(Path(__file__).resolve().parents[3] / "compose" / "scenarios"
                           / "forest.toml")
    terrain = World(forest).terrain_map
    local = make_planner_on(with_overrides(forest, {"planner.name": "fake_plugins:Good"}),
                            terrain)
    seer = make_planner_on(with_overrides(forest, {"planner.name": "fake_plugins:Seer"}),
                           terrain, privileged=True)
    assert isinstance(local, _Good)
    assert isinstance(seer, _Seer)
    assert len(local.waypoints) > len(forest.waypoints)  # the global path's
    assert seer.waypoints == forest.waypoints  # the ones the world judges
