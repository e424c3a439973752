"""Scenarios written back to TOML read back as the same scenario."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from compose.run.toml_out import scenario_to_toml
from protocol.errors import ScenarioError
from protocol.scenario import Scenario, load_scenario, parse_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = sorted((ROOT / "compose" / "scenarios").glob("*.toml"))
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"


def test_both_example_scenarios_are_found() -> None:
    assert {p.name for p in SCENARIOS} >= {"paper.toml", "patrol.toml"}


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_example_scenarios_round_trip(path: Path) -> None:
    scenario = load_scenario(path)
    assert parse_scenario(scenario_to_toml(scenario)) == scenario


def test_default_scenario_round_trips_and_is_complete() -> None:
    text = scenario_to_toml(Scenario())
    assert parse_scenario(text) == Scenario()
    data = tomllib.loads(text)
    assert set(data) == {"seed", "waypoints", "name", "map", "ugv", "uav", "obstacles",
                         "sensor", "tracker", "planner", "timing", "links", "terrain",
                         "global_path", "onboard", "mapping"}


def test_non_finite_float_is_refused() -> None:
    # Built around the validator: a scenario cannot hold inf, but the writer must refuse it.
    bad = replace(Scenario(), map=replace(Scenario().map, width=math.inf))
    with pytest.raises(ValueError, match="non-finite"):
        scenario_to_toml(bad)


finite = st.floats(allow_nan=False, allow_infinity=False)
point = st.tuples(st.floats(0, 10, allow_nan=False), st.floats(0, 10, allow_nan=False))


@st.composite
def overrides(draw: st.DrawFn) -> dict[str, Any]:
    o: dict[str, Any] = {
        "seed": draw(st.integers(0, 2**63 - 1)),
        # Basic multilingual plane only; characters beyond it: see the test below.
        "name": draw(st.text(st.characters(max_codepoint=0xFFFF, exclude_categories=["Cs"]),
                             max_size=20)),
        "obstacles.count": draw(st.integers(0, 50)),
        "planner.name": draw(st.sampled_from(["paper", "straight"])),
        "planner.params.critical_radius": draw(st.floats(0.25, 1e6, allow_nan=False)),
        # the tracker uses the noise, and sees the whole critical area
        "sensor.perception": "tracker",
        "sensor.sensing_radius": 1e6,
        "sensor.position_noise": draw(st.floats(0, 1e3, allow_nan=False)),
        "tracker.publish_tentative": draw(st.booleans()),
        "waypoints": [list(p) for p in draw(st.lists(point, min_size=1, max_size=5))],
        "map.dt": draw(st.floats(1e-9, 1.0, allow_nan=False)),
    }
    return o


@settings(max_examples=60, deadline=None)
@given(base=st.sampled_from(SCENARIOS), changes=overrides())
def test_with_overrides_variants_round_trip(base: Path, changes: dict[str, Any]) -> None:
    loaded = load_scenario(base)
    # Waypoints drawn on a 10 x 10 m square, scaled to the base's map (a corridor is 3 m wide).
    w, h = loaded.map.width / 10, loaded.map.height / 10
    changes = {**changes, "waypoints": [[x * w, y * h] for x, y in changes["waypoints"]]}
    try:
        scenario = with_overrides(loaded, changes)
    except ScenarioError as exc:  # a waypoint drawn inside a building is refused, rightly
        assert "terrain." in str(exc)  # noqa: PT017
        assume(False)
    again = parse_scenario(scenario_to_toml(scenario))
    assert again == scenario
    assert again.planner.params["critical_radius"] == changes["planner.params.critical_radius"]
    assert again.name == changes["name"]


@pytest.mark.parametrize("name", ["\U0001F680 rover", "\U00010000"])
def test_names_beyond_the_basic_plane_round_trip(name: str) -> None:
    # Regression: json.dumps escapes U+10000 and above as a surrogate pair (\ud83d\ude80),
    # which TOML rejects ("Escaped character is not a Unicode scalar value"); toml_out
    # writes its own escapes instead.
    scenario = with_overrides(Scenario(), {"name": name})
    assert parse_scenario(scenario_to_toml(scenario)).name == name


@settings(max_examples=30, deadline=None)
@given(value=finite.filter(lambda v: v > 0))
def test_float_fields_keep_every_bit(value: float) -> None:
    scenario = with_overrides(load_scenario(PAPER), {"planner.speed": value})
    assert parse_scenario(scenario_to_toml(scenario)).planner.speed.hex() == value.hex()
