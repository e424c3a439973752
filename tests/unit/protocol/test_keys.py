"""protocol.keys: every key under ``cosim/<run>/``, runs disjoint, run names validated."""

from __future__ import annotations

import pytest
import zenoh
from hypothesis import assume, given
from hypothesis import strategies as st

from protocol.errors import ProtocolError
from protocol.keys import ROOT, RunKeys

NODES = ("world_sim", "uav_observer", "ugv_planner")
PROPERTIES = sorted(name for name, value in vars(RunKeys).items() if isinstance(value, property))

run_names = st.from_regex(r"[A-Za-z0-9_-]{1,64}", fullmatch=True)
node_names = st.from_regex(r"[A-Za-z0-9_-]{1,64}", fullmatch=True)


def _keys(keys: RunKeys) -> list[str]:
    """Every key (and key expression) a run uses."""
    return [getattr(keys, name) for name in PROPERTIES] + [keys.alive(n) for n in NODES]


def test_the_design_table_keys() -> None:
    keys = RunKeys("r1")
    assert keys.world_truth == "cosim/r1/world/truth"
    assert keys.world_events == "cosim/r1/world/events"
    assert keys.world_scenario == "cosim/r1/world/scenario"
    assert keys.uav_tracks == "cosim/r1/uav/tracks"
    assert keys.uav_mavlink == "cosim/r1/uav/mavlink"
    assert keys.ugv_telemetry == "cosim/r1/ugv/mavlink/telemetry"
    assert keys.ugv_command == "cosim/r1/ugv/mavlink/command"
    assert keys.ugv_plan == "cosim/r1/ugv/plan"
    assert keys.alive("world_sim") == "cosim/r1/alive/world_sim"
    assert keys.alive_all == "cosim/r1/alive/*"
    assert keys.all == "cosim/r1/**"


def test_a_fleet_vehicles_keys_carry_its_id_and_the_worlds_stay_shared() -> None:
    keys = RunKeys("r1").of_vehicles("a", "west")
    assert keys.ugv_command == "cosim/r1/ugv/a/mavlink/command"
    assert keys.ugv_telemetry == "cosim/r1/ugv/a/mavlink/telemetry"
    assert keys.ugv_plan == "cosim/r1/ugv/a/plan"
    assert keys.ugv_tracks == "cosim/r1/ugv/a/tracks"
    assert keys.uav_tracks == "cosim/r1/uav/west/tracks"
    assert keys.uav_mavlink == "cosim/r1/uav/west/mavlink"
    assert keys.uav_map == "cosim/r1/uav/west/map"
    assert keys.world_truth == RunKeys("r1").world_truth
    assert keys.vehicle_events("a") == "cosim/r1/world/events/a"
    assert zenoh.KeyExpr(keys.fleet_events).intersects(zenoh.KeyExpr(keys.vehicle_events("a")))
    b = RunKeys("r1").of_vehicles("b", "east")
    own = {n: getattr(keys, n) for n in ("ugv_command", "ugv_telemetry", "ugv_plan",
                                          "ugv_tracks", "uav_tracks", "uav_mavlink")}
    assert not {getattr(b, n) for n in own} & set(own.values())


@pytest.mark.parametrize("bad", ["a/b", "*", "a b", "x" * 33])
def test_a_vehicle_id_that_is_no_key_chunk_is_refused(bad: str) -> None:
    with pytest.raises(ProtocolError, match="vehicle id"):
        RunKeys("r1").of_vehicles(bad)


def test_the_property_walk_sees_every_key() -> None:
    assert set(PROPERTIES) >= {"world_truth", "world_events", "world_scenario", "uav_tracks",
                               "uav_mavlink", "ugv_telemetry", "ugv_command", "ugv_plan",
                               "alive_all", "all", "prefix"}


@given(run_names)
def test_every_key_lives_under_the_run_namespace(run: str) -> None:
    keys = RunKeys(run)
    assert keys.prefix == f"{ROOT}/{run}"
    for key in _keys(keys):
        assert key == keys.prefix or key.startswith(f"cosim/{run}/"), key


@given(run_names)
def test_every_key_is_a_canonical_zenoh_key_expression(run: str) -> None:
    for key in _keys(RunKeys(run)):
        assert str(zenoh.KeyExpr.autocanonize(key)) == key
        assert zenoh.KeyExpr(key).intersects(zenoh.KeyExpr(RunKeys(run).all))


def test_data_keys_of_one_run_are_distinct() -> None:
    keys = _keys(RunKeys("r"))
    assert len(keys) == len(set(keys))


@given(run_names, run_names)
def test_two_runs_have_disjoint_keys(a: str, b: str) -> None:
    assume(a != b)
    keys_a, keys_b = RunKeys(a), RunKeys(b)
    assert not set(_keys(keys_a)) & set(_keys(keys_b))
    everything_b = zenoh.KeyExpr(keys_b.all)
    for key in _keys(keys_a):
        assert not zenoh.KeyExpr(key).intersects(everything_b), (key, keys_b.all)


def test_a_run_whose_name_is_a_prefix_of_another_stays_apart() -> None:
    short, long = RunKeys("a"), RunKeys("ab")
    assert not zenoh.KeyExpr(long.world_truth).intersects(zenoh.KeyExpr(short.all))
    assert not zenoh.KeyExpr(short.world_truth).intersects(zenoh.KeyExpr(long.all))


@pytest.mark.parametrize("run", ["", "a/b", "/a", "a/", "*", "**", "a*", "$", "$*", "a$b",
                                 "a b", " a", "a\n", "\t", "x" * 65, "é", "a.b", "?", "#",
                                 "a\x00"])
def test_invalid_run_name_is_rejected(run: str) -> None:
    with pytest.raises(ProtocolError, match="run"):
        RunKeys(run)


@pytest.mark.parametrize("run", ["a", "run-1_A", "x" * 64, "0", "-", "_"])
def test_valid_run_names_are_accepted(run: str) -> None:
    assert RunKeys(run).run == run


@given(st.text(max_size=70))
def test_run_names_outside_the_alphabet_are_rejected(run: str) -> None:
    valid = 1 <= len(run) <= 64 and all(c.isascii() and (c.isalnum() or c in "_-") for c in run)
    if valid:
        assert RunKeys(run).prefix == f"cosim/{run}"
    else:
        with pytest.raises(ProtocolError):
            RunKeys(run)


@given(run_names, node_names)
def test_alive_keys_live_under_alive_all(run: str, node: str) -> None:
    keys = RunKeys(run)
    assert keys.alive(node) == f"cosim/{run}/alive/{node}"
    assert zenoh.KeyExpr(keys.alive(node)).intersects(zenoh.KeyExpr(keys.alive_all))


@pytest.mark.parametrize("node", ["", "a/b", "*", "**", "$", "a b", "x" * 65])
def test_invalid_node_name_is_rejected(node: str) -> None:
    with pytest.raises(ProtocolError, match="node"):
        RunKeys("r").alive(node)


def test_keys_are_values() -> None:
    assert RunKeys("r") == RunKeys("r")
    assert hash(RunKeys("r")) == hash(RunKeys("r"))
    with pytest.raises(AttributeError):
        RunKeys("r").run = "other"  # type: ignore[misc]
