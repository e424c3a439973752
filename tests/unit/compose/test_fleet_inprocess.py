"""compose.run.fleet_inprocess: a fleet episode is deterministic, each planner reads the
drones' tracks without its own body, and sweep rows' ``success`` is "every UGV reached"."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from compose.run import fleet_report
from compose.run.fleet_inprocess import ROBOT_ID_BASE, own_view, run_fleet_episode
from compose.run.inprocess import run_episode
from compose.study.sweep import Grid, run_sweep
from protocol.errors import CosimError
from protocol.messages import Track, TrackList, VehicleState
from protocol.scenario import from_dict, load_scenario, parse_scenario, to_dict, with_overrides
from tests.fleets import Drone, fleet_toml

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"


def small(planner: str = "sampling", obstacles: int = 3) -> str:
    """UGVs a and b crossing the default map, one drone serving both."""
    return fleet_toml("small-fleet", seed=3, ugvs="ab", uavs=(Drone("top", (5.0, 5.0)),),
                      map_size=None, obstacles=obstacles, planner=planner,
                      perception="tracker")


SMALL = small()


def test_the_same_seed_gives_the_same_fleet_episode_three_times() -> None:
    s = parse_scenario(SMALL)
    runs = [run_fleet_episode(s) for _ in range(3)]
    assert len({r.digest for r in runs}) == 1
    assert len({(r.outcome, r.ticks, r.vehicles, r.events) for r in runs}) == 1
    assert runs[0].ticks > 10
    assert len(runs[0].vehicles) == 2
    other = run_fleet_episode(with_overrides(s, {"seed": 4}))
    assert other.digest != runs[0].digest


def test_robots_blind_to_each_other_collide_and_the_collision_is_a_robot_one() -> None:
    s = parse_scenario(small("straight", obstacles=0))
    r = run_fleet_episode(s)  # straight lines through the map's centre, at the same speed
    assert r.outcome == "collision"
    assert r.collisions("robot") == 2
    assert [v.collided_with for v in r.vehicles] == ["robot", "robot"]
    assert r.first_collision == r.vehicles[0].time


def _track(i: int, x: float, y: float) -> Track:
    return Track(i, x, y, 0.0, 0.0, (0.0,) * 16, 0.25)


def test_a_planner_drops_its_own_body_and_keeps_the_other_robots() -> None:
    tracks = TrackList(0, 0.0, 0, (_track(0, 1.02, 1.0), _track(1, 5.0, 5.0),
                                   _track(2, 8.0, 8.0)))
    states = [VehicleState(1.0, 1.0, 0.0), VehicleState(5.0, 5.1, 0.0)]
    view = own_view(tracks, 0, states, (0.5, 0.5))
    assert [k.id for k in view.tracks] == [1, 2]  # the other robot is an unlabelled track
    known = own_view(tracks, 0, states, (0.5, 0.5), radii=(0.25, 0.25))
    assert [k.id for k in known.tracks] == [2, ROBOT_ID_BASE + 1]
    assert (known.tracks[-1].x, known.tracks[-1].y) == (5.0, 5.1)


def test_sweep_rows_carry_all_reached_in_success_beside_each_vehicle(tmp_path: Path) -> None:
    s = parse_scenario(small(obstacles=1))
    grid = Grid((("planner.name", ("straight", "sampling")),))
    rows = run_sweep(s, grid, 2, tmp_path, workers=1)
    assert len(rows) == 4
    with (tmp_path / "episodes.csv").open() as f:
        header = next(csv.reader(f))
    for column in ("success", "reached", "makespan", "robot_collisions", "a_outcome",
                   "b_time"):
        assert column in header
    for row in rows:
        every = row["a_outcome"] == row["b_outcome"] == "success"
        assert row["success"] == str(int(every))
        assert (row["outcome"] == "success") == every
        assert int(row["reached"]) == (row["a_outcome"] == "success") + (
            row["b_outcome"] == "success")
    assert {r["success"] for r in rows if r["planner.name"] == "straight"} == {"0"}


@pytest.mark.parametrize(("seed", "model"), [(1, "kinematic"), (3, "kinematic"), (2, "rover")])
def test_a_fleet_of_one_drives_the_one_robot_episode_bit_for_bit(seed: int, model: str) -> None:
    """The fleet's world, observer wiring and own-body filter change nothing for one robot
    (ideal perception: its own body is the only extra track, and it is dropped)."""
    s = with_overrides(load_scenario(PAPER), {"seed": seed, "ugv.model": model})
    data = to_dict(s)
    data["ugvs"] = [{"id": "solo", "start": list(s.ugv.start),
                     "waypoints": [list(w) for w in s.waypoints]}]
    one = run_episode(s)
    fleet = run_fleet_episode(from_dict(data))
    (solo,) = fleet.vehicles
    assert (solo.outcome, solo.time, solo.path_length, solo.min_separation) == (
        one.outcome, one.time, one.path_length, one.min_separation)
    assert fleet.ticks == one.ticks


def test_the_fleet_report_splits_each_robots_end(tmp_path: Path) -> None:
    s = parse_scenario(small("straight", obstacles=0))
    run_sweep(s, Grid(()), 2, tmp_path, workers=1)
    assert fleet_report.main([str(tmp_path), "x"]) == 0
    with (tmp_path / "x-vehicles.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [(r["ugv"], r["robot"], r["reached"]) for r in table] == [
        ("a", "1.0000", "0.0000"), ("b", "1.0000", "0.0000")]
    with (tmp_path / "x-outcomes.csv").open() as f:
        (fleet,) = list(csv.DictReader(f))
    assert (fleet["all_reached"], fleet["robot_collision_trials"]) == ("0.0000", "2")
    assert (tmp_path / "x.png").read_bytes()[:4] == b"\x89PNG"


def test_a_sweep_refuses_a_bad_planner_of_one_fleet_robot_before_it_runs(
        tmp_path: Path) -> None:
    s = parse_scenario(SMALL + '[ugvs.planner]\nparams = { no_such_knob = 1 }\n')
    with pytest.raises(CosimError, match=r"^ugvs\[1\]: planner.params.no_such_knob"):
        run_sweep(s, Grid(()), 1, tmp_path / "out", workers=1)
    assert not (tmp_path / "out").exists()



def test_the_fleet_trajectory_digest_is_the_seeds_and_no_other_seeds() -> None:
    s = parse_scenario(SMALL)
    a, b = run_fleet_episode(s), run_fleet_episode(s)
    assert a.trajectory == b.trajectory
    assert len(a.trajectory) == 64
    assert run_fleet_episode(with_overrides(s, {"seed": 4})).trajectory != a.trajectory


def test_the_outcome_lines_give_the_fleet_then_each_robot() -> None:
    text = fleet_report.outcome_lines("collision", [
        fleet_report.VehicleEnd("a", "success", 9.4),
        fleet_report.VehicleEnd("b", "collision", 3.2, "robot")])
    head, a, b = text.splitlines()
    assert head == ("outcome=collision reached=1/2 makespan=none first_collision=3.2s "
                    "robot_collisions=1 obstacle_collisions=0 terrain_collisions=0")
    assert (a, b) == ("  a: outcome=success time=9.4s",
                      "  b: outcome=collision time=3.2s hit=robot")
