"""protocol.scenario: example files load, defaults are the paper's, bad input is named."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol.errors import ScenarioError
from protocol.scenario import (
    Scenario,
    from_dict,
    load_scenario,
    parse_scenario,
    to_dict,
    with_overrides,
)

REPO_ROOT = Path(__file__).resolve().parents[3]
SCENARIO_DIR = REPO_ROOT / "compose" / "scenarios"
EXAMPLES = sorted(SCENARIO_DIR.glob("*.toml"))


def _error(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    return str(info.value)


def _override_error(overrides: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as info:
        with_overrides(Scenario(), overrides)
    return str(info.value)


# ------------------------------------------------------------------ example files

def test_the_example_scenarios_are_found() -> None:
    assert {p.name for p in EXAMPLES} >= {"paper.toml", "patrol.toml"}


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_scenario_loads(path: Path) -> None:
    scenario = load_scenario(path)
    assert isinstance(scenario, Scenario)
    assert scenario.name == path.stem
    assert from_dict(to_dict(scenario)) == scenario


def test_paper_scenario_is_the_defaults_spelled_out() -> None:
    paper = load_scenario(SCENARIO_DIR / "paper.toml")
    assert paper == dataclasses.replace(Scenario(), seed=1, name="paper")


def test_patrol_scenario_values() -> None:
    patrol = load_scenario(SCENARIO_DIR / "patrol.toml")
    assert (patrol.map.width, patrol.map.height) == (20.0, 12.0)
    assert patrol.waypoints == ((6.0, 10.0), (12.0, 2.0), (18.0, 10.0), (19.0, 1.0))
    assert patrol.uav.mode == "follow"
    assert patrol.sensor.perception == "tracker"
    assert patrol.path_length == pytest.approx(math.sqrt(106) + 10 + 10 + math.sqrt(82))


def test_name_defaults_to_the_file_stem(tmp_path: Path) -> None:
    path = tmp_path / "yard_7.toml"
    path.write_text("seed = 3\n", encoding="utf-8")
    assert load_scenario(path).name == "yard_7"


def test_load_accepts_a_string_path() -> None:
    assert load_scenario(str(SCENARIO_DIR / "paper.toml")).name == "paper"


# ------------------------------------------------------------------ defaults (docs/paper.md)

def test_defaults_are_the_papers() -> None:
    s = Scenario()
    assert (s.map.width, s.map.height) == (10.0, 10.0)
    assert s.ugv.start == (0.0, 0.0)
    assert s.waypoints == ((10.0, 10.0),)
    assert s.ugv.max_speed == s.obstacles.max_speed == 2.0          # V
    assert s.ugv.max_acceleration == s.obstacles.max_acceleration == 2.0  # A
    assert s.map.dt == 0.1
    assert s.ugv.radius == s.obstacles.radius == 0.25
    assert s.planner.params == {}              # the paper planner's defaults: r_ca = 3 m


def test_empty_toml_and_empty_dict_give_the_defaults() -> None:
    assert parse_scenario("") == Scenario()
    assert from_dict({}) == Scenario()


# ------------------------------------------------------------------ unknown keys

@pytest.mark.parametrize(("text", "key", "suggestion"), [
    ("sede = 1", "sede", "seed"),
    ("waypoint = [[1.0, 1.0]]", "waypoint", "waypoints"),
    ("[plannr]\nspeed = 1.0", "plannr", "planner"),
    ("[planner]\nsped = 3.0", "planner.sped", "speed"),
    ("[map]\nwidht = 10.0", "map.widht", "width"),
    ("[tracker]\nconfirm_hit = 3", "tracker.confirm_hit", "confirm_hits"),
    ("[sensor]\nlatncy = 0.1", "sensor.latncy", "latency"),
])
def test_unknown_key_gives_did_you_mean(text: str, key: str, suggestion: str) -> None:
    message = _error(text)
    assert message.startswith(f"{key}: unknown key")
    assert f"did you mean {suggestion!r}" in message


def test_unknown_key_with_no_close_match_lists_the_known_keys() -> None:
    message = _error("[timing]\nxyzzy = 1")
    assert "timing.xyzzy" in message
    assert "lockstep_timeout" in message


def test_unknown_key_in_a_file_names_the_file_and_the_key(tmp_path: Path) -> None:
    path = tmp_path / "typo.toml"
    path.write_text("[ugv]\nmax_sped = 2.0\n", encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(path) in str(info.value)
    assert "ugv.max_sped" in str(info.value)
    assert "did you mean 'max_speed'" in str(info.value)


# ------------------------------------------------------------------ wrong types

@pytest.mark.parametrize(("text", "key"), [
    ('seed = "one"', "seed"),
    ("seed = 1.5", "seed"),
    ("seed = true", "seed"),
    ("name = 3", "name"),
    ("map = 3", "map"),
    ('[map]\nwidth = "ten"', "map.width"),
    ("[map]\nwidth = true", "map.width"),
    ("[map]\nwidth = [10.0]", "map.width"),
    ("[map]\nwidth = inf", "map.width"),
    ("[map]\ndt = nan", "map.dt"),
    ("[tracker]\npublish_tentative = 1", "tracker.publish_tentative"),
    ("[tracker]\nconfirm_hits = 3.0", "tracker.confirm_hits"),
    ("[ugv]\nstart = 3", "ugv.start"),
    ("[ugv]\nstart = [0.0]", "ugv.start"),
    ("[ugv]\nstart = [0.0, 1.0, 2.0]", "ugv.start"),
    ('[ugv]\nstart = [0.0, "a"]', "ugv.start[1]"),
    ('waypoints = [[1.0, "x"]]', "waypoints[0][1]"),
    ("waypoints = [1.0, 2.0]", "waypoints[0]"),
    ('[planner]\nname = 3', "planner.name"),
    ('[planner]\nparams = 3', "planner.params"),
    ("[uav]\nmode = 1", "uav.mode"),
    ('[sensor]\nfootprint = 3', "sensor.footprint"),
])
def test_wrong_type_names_the_key(text: str, key: str) -> None:
    assert _error(text).startswith(f"{key}:")


def test_integer_is_accepted_for_a_float() -> None:
    scenario = parse_scenario("[map]\nwidth = 12")
    assert scenario.map.width == 12.0
    assert type(scenario.map.width) is float


def test_integer_too_large_for_a_float_is_a_scenario_error() -> None:
    """An OverflowError (math.isfinite(10**400) raises it) is a ScenarioError too."""
    assert _error("[map]\nwidth = 1" + "0" * 400).startswith("map.width:")


# ------------------------------------------------------------------ out of range

OUT_OF_RANGE = [
    ("map.width", 0.0),
    ("map.height", -1.0),
    ("map.dt", 0.0),
    ("map.dt", 1.5),
    ("map.timeout_per_metre", 0.0),
    ("ugv.radius", 0.0),
    ("ugv.max_speed", -2.0),
    ("ugv.max_acceleration", 0.0),
    ("ugv.start", [-1.0, 0.0]),
    ("ugv.start", [0.0, 10.5]),
    ("obstacles.count", -1),
    ("obstacles.count", 10_001),
    ("obstacles.segment_duration", [3.0, 1.0]),
    ("obstacles.segment_duration", [0.0, 1.0]),
    ("obstacles.start_clearance", -0.1),
    ("uav.altitude", 0.0),
    ("planner.speed", 0.0),
    ("sensor.sensing_radius", 0.0),
    ("sensor.field_of_view", 4.0),
    ("sensor.detection_probability", 1.5),
    ("sensor.position_noise", -0.1),
    ("sensor.latency", -0.1),
    ("tracker.gate_probability", 1.0),
    ("tracker.confirm_hits", 6),
    ("tracker.confirm_hits", 0),
    ("tracker.confirm_window", 0),
    ("tracker.delete_misses", 0),
    ("tracker.max_position_variance", 0.0),
    ("tracker.process_noise", 0.0),
    ("timing.tracks_stale", 0.0),
    ("timing.speed_factor", -1.0),
    ("waypoints", []),
]


@pytest.mark.parametrize(("key", "value"), OUT_OF_RANGE,
                         ids=[f"{k}={v}" for k, v in OUT_OF_RANGE])
def test_out_of_range_value_names_the_key(key: str, value: Any) -> None:
    assert _override_error({key: value}).startswith(f"{key}:")


def test_waypoint_outside_the_map_is_named_by_index() -> None:
    message = _override_error({"waypoints": [[5.0, 5.0], [11.0, 5.0]]})
    assert message.startswith("waypoints[1]:")


def test_out_of_range_in_toml_names_the_key() -> None:
    assert _error("[planner]\nspeed = -0.2").startswith("planner.speed:")


@pytest.mark.parametrize(("key", "value"), [
    ("map.dt", 1.0),
    ("sensor.detection_probability", 0.0),
    ("sensor.detection_probability", 1.0),
    ("tracker.confirm_hits", 5),
    ("obstacles.count", 0),
    ("obstacles.count", 10_000),
    ("obstacles.segment_duration", [2.0, 2.0]),
    ("ugv.start", [10.0, 0.0]),
])
def test_boundary_values_are_accepted(key: str, value: Any) -> None:
    section, name = key.split(".")
    tracked = with_overrides(Scenario(), {"sensor.perception": "tracker"})  # uses p_d
    scenario = with_overrides(tracked, {key: value})
    expected = tuple(value) if isinstance(value, list) else value
    assert getattr(getattr(scenario, section), name) == expected


# ------------------------------------------------------------------ files

def test_missing_file_raises_and_never_falls_back(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError, match="not found") as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_directory_is_not_a_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError):
        load_scenario(tmp_path)


@pytest.mark.parametrize("text", ["seed = ", "seed = 1\nseed = 2", "[map\nwidth = 1.0",
                                  "waypoints = [[1.0, 1.0]", "= 3"])
def test_invalid_toml_raises(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="not valid TOML"):
        parse_scenario(text)


def test_file_that_is_not_utf8_raises_scenario_error(tmp_path: Path) -> None:
    """UnicodeDecodeError (a ValueError, not an OSError) is a ScenarioError too."""
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe seed = 1\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


# ------------------------------------------------------------------ to_dict / from_dict

overrides = st.fixed_dictionaries({
    "seed": st.integers(min_value=0, max_value=2**32 - 1),
    "planner.params.critical_radius": st.floats(min_value=0.25, max_value=10.0),
    "planner.speed": st.floats(min_value=0.01, max_value=5.0),
    "obstacles.count": st.integers(min_value=0, max_value=10_000),
    "map.dt": st.floats(min_value=1e-3, max_value=1.0),
    "sensor.perception": st.just("tracker"),
    "sensor.sensing_radius": st.just(10.0),
    "sensor.position_noise": st.floats(min_value=0.0, max_value=1.0),
    "sensor.detection_probability": st.floats(min_value=0.0, max_value=1.0),
})


@given(overrides)
def test_to_dict_from_dict_round_trip(values: dict[str, Any]) -> None:
    scenario = with_overrides(Scenario(), values)
    assert from_dict(to_dict(scenario)) == scenario
    assert scenario.planner.params["critical_radius"] == values["planner.params.critical_radius"]
    assert scenario.obstacles.count == values["obstacles.count"]


@given(overrides)
def test_to_dict_survives_msgpack(values: dict[str, Any]) -> None:
    scenario = with_overrides(Scenario(), values)
    wire = msgpack.unpackb(msgpack.packb(to_dict(scenario)), raw=False)
    assert from_dict(wire) == scenario


def test_to_dict_is_plain_data() -> None:
    def plain(value: Any) -> bool:
        if isinstance(value, dict):
            return all(isinstance(k, str) and plain(v) for k, v in value.items())
        if isinstance(value, list):
            return all(plain(v) for v in value)
        return isinstance(value, str | int | float | bool)

    data = to_dict(load_scenario(SCENARIO_DIR / "patrol.toml"))
    assert plain(data)
    assert data["planner"]["speed"] == 2.0


# ------------------------------------------------------------------ with_overrides

def test_with_overrides_returns_a_copy() -> None:
    base = Scenario()
    changed = with_overrides(base, {"planner.speed": 1.5, "seed": 9})
    assert (changed.planner.speed, changed.seed) == (1.5, 9)
    assert (base.planner.speed, base.seed) == (2.0, 0)
    assert changed.map == base.map


def test_with_overrides_can_replace_a_whole_table() -> None:
    changed = with_overrides(Scenario(), {"map": {"width": 20.0}})
    assert changed.map.width == 20.0
    assert changed.map.height == 10.0


@pytest.mark.parametrize(("key", "suggestion"), [
    ("planner.sped", "speed"),
    ("sed", "seed"),
    ("timing.lockstep_timout", "lockstep_timeout"),
])
def test_with_overrides_unknown_key_gives_the_hint(key: str, suggestion: str) -> None:
    message = _override_error({key: 1.0})
    assert message.startswith(f"{key}: unknown key")
    assert f"did you mean {suggestion!r}" in message


def test_with_overrides_unknown_table_gives_the_hint() -> None:
    """with_overrides says "did you mean" for a table that is not in the scenario."""
    message = _override_error({"plannr.speed": 4.0})
    assert "plannr" in message
    assert "did you mean 'planner'" in message


def test_with_overrides_below_a_value_is_rejected() -> None:
    assert _override_error({"seed.x": 1}).startswith("seed:")


def test_with_overrides_checks_the_type() -> None:
    assert _override_error({"planner.speed": "big"}).startswith("planner.speed:")


# ------------------------------------------------------------------ timeout, path_length

def test_default_path_length_and_timeout() -> None:
    s = Scenario()
    assert s.path_length == pytest.approx(math.sqrt(200.0))
    assert s.timeout == pytest.approx(3.0 * math.sqrt(200.0))


def test_path_length_sums_the_legs_from_the_start() -> None:
    s = with_overrides(Scenario(), {"ugv.start": [1.0, 1.0],
                                    "waypoints": [[4.0, 5.0], [4.0, 1.0], [4.0, 1.0]]})
    assert s.path_length == pytest.approx(5.0 + 4.0 + 0.0)


def test_timeout_scales_with_timeout_per_metre() -> None:
    s = with_overrides(Scenario(), {"waypoints": [[3.0, 4.0]], "map.timeout_per_metre": 2.5})
    assert s.path_length == pytest.approx(5.0)
    assert s.timeout == pytest.approx(12.5)


# ------------------------------------------------------------------ cross-field checks

@pytest.mark.parametrize(("key", "value"), [
    ("sensor.latency", 0.2), ("sensor.position_noise", 0.2), ("sensor.radius_noise", 0.1),
    ("sensor.detection_probability", 0.5), ("sensor.clutter_rate", 2.0)])
def test_a_sensor_model_setting_under_ideal_perception_is_an_error_naming_both_keys(
        key: str, value: float) -> None:
    message = _override_error({key: value})
    assert message.startswith(f"{key}: {value!r} is ignored by sensor.perception = \"ideal\"")
    tracked = with_overrides(Scenario(), {"sensor.perception": "tracker", key: value})
    assert getattr(tracked.sensor, key.split(".")[1]) == value


def test_ideal_perception_accepts_the_sensor_settings_it_does_not_model() -> None:
    ideal = with_overrides(Scenario(), {"sensor.sensing_radius": 2.0, "sensor.rate": 5.0})
    assert ideal.sensor.perception == "ideal"




@pytest.mark.parametrize(("key", "value", "why"), [
    ("onboard.max_range", 0.0, "must be > 0"),
    ("onboard.field_of_view", 7.0, "must be in (0, 2 pi] rad"),
    ("onboard.range_noise", -0.1, "must be >= 0"),
    ("onboard.detection_probability", 1.5, "must be in [0, 1]"),
    ("onboard.rate", 0.0, "must be > 0"),
    ("onboard.latency", -1.0, "must be >= 0"),
    ("onboard.tracker.confirm_window", 0, "must be >= 1"),
    ("onboard.tracker.confirm_hits", 6, "must be in [1, onboard.tracker.confirm_window = 5]"),
    ("onboard.tracker.process_noise", 0.0, "must be > 0"),
])
def test_onboard_values_out_of_range_name_the_key(key: str, value: float, why: str) -> None:
    with pytest.raises(ScenarioError) as info:
        with_overrides(Scenario(), {key: value})
    assert str(info.value) == f"{key}: {value!r} {why}"


def test_onboard_platforms_are_named_and_drone_is_the_default() -> None:
    assert Scenario().onboard.platforms == "drone"
    assert parse_scenario('[onboard]\nplatforms = "fused"\n').onboard.platforms == "fused"
    with pytest.raises(ScenarioError, match=r"onboard.platforms: 'ugv' is not one of"):
        parse_scenario('[onboard]\nplatforms = "ugv"\n')
    with pytest.raises(ScenarioError, match=r"onboard.max_rang: unknown key \(did you mean "
                                            r"'max_range'\?\)"):
        parse_scenario("[onboard]\nmax_rang = 3.0\n")
