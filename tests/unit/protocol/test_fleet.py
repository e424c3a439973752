"""protocol.fleet: [[ugvs]]/[[uavs]] load over the single tables' defaults, bad fleets are
refused naming the key, and a one-vehicle scenario loads to exactly what it always did."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from protocol.errors import ScenarioError
from protocol.fleet import follows, is_fleet, serving, uav_scenarios, ugv_ids, ugv_scenarios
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


def test_cosim_up_refuses_a_fleet_in_one_line_with_exit_2() -> None:
    done = subprocess.run([sys.executable, "-m", "compose", "up", "fleet"], cwd=ROOT,
                          capture_output=True, text=True, check=False, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1
    assert "in-process" in lines[0]
    assert "cosim sweep" in lines[0]
