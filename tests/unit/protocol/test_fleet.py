"""protocol.fleet: [[ugvs]]/[[uavs]] load over the single tables' defaults, bad fleets are
refused naming the key, and a one-vehicle scenario loads to exactly what it always did."""

from __future__ import annotations

from pathlib import Path

import pytest

from protocol.errors import ProtocolError, ScenarioError
from protocol.fleet import (
    MAX_VEHICLES,
    follows,
    is_fleet,
    serving,
    uav_scenarios,
    ugv_ids,
    ugv_scenarios,
)
from protocol.fleet_processes import (
    planner_system,
    refuse_processes,
    uav_system,
    ugv_seat,
    ugv_system,
    vehicle_keys,
)
from protocol.keys import RunKeys
from protocol.mavlink import PLANNER_SYSTEM, UAV_SYSTEM, UGV_SYSTEM
from protocol.scenario import Scenario, from_dict, load_scenario, parse_scenario, to_dict

ROOT = Path(__file__).resolve().parents[3]
BASE = """
[planner]
name = "sampling"
speed = 1.5
[ugv]
max_speed = 1.8
"""
TWO = BASE + """
[[ugvs]]
id = "a"
start = [0.0, 0.0]
goal = [10.0, 10.0]
[[ugvs]]
id = "b"
start = [10.0, 0.0]
waypoints = [[5.0, 5.0], [0.0, 10.0]]
model = "rover"
[ugvs.planner]
name = "paper"
"""


def _error(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    return str(info.value)


def test_vehicles_take_the_single_tables_as_defaults_and_their_own_keys_over_them() -> None:
    s = parse_scenario(TWO)
    a, b = ugv_scenarios(s)
    assert ugv_ids(s) == ("a", "b")
    assert (a.ugv.start, a.waypoints, a.ugv.model) == ((0.0, 0.0), ((10.0, 10.0),), "kinematic")
    assert (b.waypoints, b.ugv.model) == (((5.0, 5.0), (0.0, 10.0)), "rover")
    assert a.ugv.max_speed == b.ugv.max_speed == 1.8  # from [ugv]
    assert (a.planner.name, a.planner.speed) == ("sampling", 1.5)
    assert (b.planner.name, b.planner.speed) == ("paper", 1.5)  # planners differ per vehicle
    assert not is_fleet(a)
    assert not is_fleet(b)
    # no [[uavs]]: one drone from [uav], serving every robot
    assert len(uav_scenarios(s)) == 1
    assert serving(s) == ((0,), (0,))


def test_drones_follow_serve_and_carry_their_own_sensor() -> None:
    s = parse_scenario(TWO + """
[[uavs]]
id = "over-a"
follow = "a"
[uavs.sensor]
sensing_radius = 5.0
[[uavs]]
id = "high"
hover_point = [5.0, 5.0]
serves = ["b"]
""")
    d0, d1 = uav_scenarios(s)
    assert (d0.uav.mode, d0.sensor.sensing_radius) == ("follow", 5.0)
    assert (d1.uav.mode, d1.sensor.sensing_radius) == ("hover", 8.0)
    assert follows(s) == (0, 0)
    assert serving(s) == ((0,), (1,))
    assert ugv_scenarios(s)[0].sensor.sensing_radius == 5.0  # its serving drone's


def test_a_fleet_survives_to_dict_and_back_and_a_single_scenario_has_no_fleet_key() -> None:
    s = load_scenario(ROOT / "compose" / "scenarios" / "fleet.toml")
    assert from_dict(to_dict(s)) == s
    assert len(ugv_ids(s)) == 5
    assert len(uav_scenarios(s)) == 2
    paper = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
    assert "fleet" not in to_dict(paper)
    assert not is_fleet(paper)
    assert "fleet" not in to_dict(Scenario())


@pytest.mark.parametrize(("extra", "key", "why"), [
    ('[[ugvs]]\nid = "a"\nstart = [1.0, 1.0]\ngoal = [2.0, 2.0]\n', "ugvs[2].id", "taken"),
    ('[[uavs]]\nid = "d"\nfollow = "zz"\n', "uavs[0].follow", "not a UGV"),
    ('[[uavs]]\nid = "d"\nmode = "follow"\n', "uavs[0].mode", "follow ="),
    ('[[uavs]]\nid = "d"\nserves = ["zz"]\n', "uavs[0].serves[0]", "not a UGV"),
    ('[[uavs]]\nid = "d"\nserves = ["a"]\n', "ugvs[1]", "served by no drone"),
    ('[[ugvs]]\nid = "c"\nstart = [0.3, 0.0]\ngoal = [2.0, 2.0]\n', "ugvs[2].start", "bodies"),
    ('[[ugvs]]\nid = "c"\nstart = [5.0, 5.0]\ngoal = [20.0, 2.0]\n', "ugvs[2]: waypoints[0]",
     "inside the map"),
    ('[[ugvs]]\nid = "c"\nstart = [5.0, 5.0]\n', "ugvs[2]", "waypoints or a goal"),
    ('[[ugvs]]\nid = "c"\nstart = [5.0, 5.0]\ngoal = [1.0, 1.0]\nwaypoints = [[1.0, 2.0]]\n',
     "ugvs[2].goal", "not both"),
    ('[[ugvs]]\nid = "c"\nstart = [5.0, 5.0]\ngoal = [1.0, 1.0]\nmodle = "rover"\n',
     "ugvs[2].modle", "did you mean 'model'"),
    ('[[ugvs]]\nid = "c"\nstart = [5.0, 5.0]\ngoal = [1.0, 1.0]\nmodel = "tank"\n',
     "ugvs[2]: ugv.model", "not one of"),
])
def test_a_bad_fleet_is_refused_naming_the_key(extra: str, key: str, why: str) -> None:
    message = _error(TWO + extra)
    assert message.startswith(key)
    assert why in message


def test_a_waypoint_in_the_terrain_is_refused_naming_the_vehicle() -> None:
    message = _error(TWO + "[terrain]\ndiscs = [{ centre = [5.0, 5.0], radius = 1.0 }]\n")
    assert message.startswith("ugvs[1]: waypoints[0]")
    assert "inside" in message


def test_the_processes_refuse_only_what_they_do_not_run_naming_the_key() -> None:
    refuse_processes(parse_scenario(TWO))  # lockstep, drones' tracks: runs as processes
    refuse_processes(parse_scenario(BASE))  # not a fleet
    for extra, key in (("[fleet]\nrobots_known = true\n", "fleet.robots_known"),
                       ('[timing]\nmode = "realtime"\n', "timing.mode")):
        with pytest.raises(ScenarioError) as info:
            refuse_processes(parse_scenario(TWO + extra))
        assert str(info.value).startswith(key)
        assert "in-process" in str(info.value)


def test_each_vehicle_has_its_own_mavlink_system_the_first_ones_the_single_ids() -> None:
    assert (ugv_system(0), uav_system(0)) == (UGV_SYSTEM, UAV_SYSTEM)
    ids = ([ugv_system(i) for i in range(MAX_VEHICLES)]
           + [uav_system(j) for j in range(MAX_VEHICLES)]
           + [planner_system(i) for i in range(MAX_VEHICLES)])
    assert len(set(ids)) == len(ids)
    assert PLANNER_SYSTEM not in ids
    assert all(1 <= i <= 255 for i in ids)


def test_a_ugv_seat_names_its_keys_its_drones_list_and_its_ids() -> None:
    s = parse_scenario(TWO + '[[uavs]]\nid = "n"\nserves = ["a"]\n'
                       '[[uavs]]\nid = "s"\nserves = ["a", "b"]\n')
    keys = RunKeys("r")
    a, b = ugv_seat(s, keys, "a"), ugv_seat(s, keys, "b")
    assert a.keys.ugv_command == "cosim/r/ugv/a/mavlink/command"
    assert b.keys.ugv_telemetry == "cosim/r/ugv/b/mavlink/telemetry"
    # a is served by both drones: its planner reads the list fused for it
    assert (a.tracks_key, a.observer) == ("cosim/r/ugv/a/tracks", "ugv_observer-a")
    assert (b.tracks_key, b.observer) == ("cosim/r/uav/s/tracks", "uav_observer-s")
    assert (a.node, b.system, b.planner_system) == ("ugv_planner-a", 3, 102)
    assert b.scenario.planner.name == "paper"
    assert vehicle_keys(s, keys, uav="n").uav_mavlink == "cosim/r/uav/n/mavlink"
    with pytest.raises(ProtocolError, match="'c' is not a UGV"):
        ugv_seat(s, keys, "c")
    with pytest.raises(ProtocolError, match="'a' is not a drone"):
        vehicle_keys(s, keys, uav="a")


@pytest.mark.parametrize("bad", ["a/b", "a*", "", "x" * 33])
def test_a_vehicle_id_that_is_no_key_chunk_is_refused(bad: str) -> None:
    message = _error(TWO.replace('id = "b"', f'id = "{bad}"'))
    assert message.startswith("ugvs[1].id")
