"""``--set key=value`` parsing and application on top of a scenario."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from compose.cli.overrides import apply_overrides, parse_assignment, parse_value
from protocol.errors import ScenarioError
from protocol.scenario import Scenario, load_scenario
from ugv_planner.registry import make_planner

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(PAPER)


@pytest.mark.parametrize(("text", "expected"), [
    ("3", 3),
    ("-2", -2),
    ("2.5", 2.5),
    ("1e-3", 0.001),
    ("true", True),
    ("false", False),
    ("[1, 2]", [1, 2]),
    ("[[1.0, 2.0], [3.0, 4.0]]", [[1.0, 2.0], [3.0, 4.0]]),
    ('"ca"', "ca"),
    ("ca", "ca"),
    ("paper", "paper"),
    ("my-run", "my-run"),
])
def test_parse_value(text: str, expected: Any) -> None:
    value = parse_value(text)
    assert value == expected
    assert type(value) is type(expected)


@pytest.mark.parametrize(("text", "expected"), [
    ("planner.speed=1.5", ("planner.speed", "1.5")),
    (" obstacles.count = 8 ", ("obstacles.count", "8")),
    ("name=a=b", ("name", "a=b")),
    ("planner.name=", ("planner.name", "")),
])
def test_parse_assignment(text: str, expected: tuple[str, str]) -> None:
    assert parse_assignment(text) == expected


@pytest.mark.parametrize("text", ["obstacles.count", "=3", " =3", ""])
def test_parse_assignment_rejects_missing_key_or_sign(text: str) -> None:
    with pytest.raises(ScenarioError, match="key=value"):
        parse_assignment(text)


def test_apply_overrides_sets_fields_and_seed(paper: Scenario) -> None:
    s = apply_overrides(paper, ["obstacles.count=8", "planner.speed=1",
                                "planner.params.critical_radius=4",
                                "waypoints=[[5.0, 5.0], [9, 1]]"], seed=42)
    assert s.obstacles.count == 8
    assert (s.planner.speed, type(s.planner.speed)) == (1.0, float)
    # a plug-in's params are typed when the plug-in builds them
    assert s.planner.params["critical_radius"] == 4
    built = make_planner(s)._params.critical_radius  # type: ignore[attr-defined]
    assert (built, type(built)) == (4.0, float)
    assert s.waypoints == ((5.0, 5.0), (9.0, 1.0))
    assert s.seed == 42
    assert s.map == paper.map
    assert s.name == paper.name


def test_apply_overrides_later_assignment_wins(paper: Scenario) -> None:
    s = apply_overrides(paper, ["obstacles.count=2", "obstacles.count=9"])
    assert s.obstacles.count == 9


def test_apply_overrides_without_changes_returns_the_scenario(paper: Scenario) -> None:
    assert apply_overrides(paper) is paper
    assert apply_overrides(paper, [], None) is paper


def test_apply_overrides_does_not_change_the_input(paper: Scenario) -> None:
    before = paper.obstacles.count
    apply_overrides(paper, ["obstacles.count=9"])
    assert paper.obstacles.count == before


@pytest.mark.parametrize(("assignment", "pattern"), [
    ("planner.critcal_radius=4", r"planner\.critcal_radius: unknown key.*speed"),
    ("planner.critical_radius=4", r"planner\.critical_radius: moved to "
                                  r"planner\.params\.critical_radius"),
    ("planer.speed=1", r"planer: not a table.*'planner'"),
    ("obstacles.count=many", r"obstacles\.count: expected an integer"),
    ("obstacles.count=-1", r"obstacles\.count"),
])
def test_apply_overrides_bad_input_names_the_key(paper: Scenario, assignment: str,
                                                 pattern: str) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        apply_overrides(paper, [assignment])


def test_apply_overrides_bad_seed(paper: Scenario) -> None:
    with pytest.raises(ScenarioError, match="seed"):
        apply_overrides(paper, seed=-1)
