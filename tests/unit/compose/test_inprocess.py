"""In-process episodes: determinism, outcomes, and the planners in an empty world."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from compose.run.inprocess import run_episode
from protocol.messages import EventKind
from protocol.scenario import Scenario, load_scenario, parse_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"
PATROL = ROOT / "compose" / "scenarios" / "patrol.toml"
OUTCOMES = {"success", "collision", "timeout"}


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(PAPER)


@pytest.mark.parametrize("path", [PAPER, PATROL])
def test_same_seed_gives_identical_recordings(path: Path) -> None:
    scenario = load_scenario(path)
    a = run_episode(scenario, record=True)
    b = run_episode(scenario, record=True)
    assert a.recording is not None
    assert b.recording is not None
    assert a.recording.truths == b.recording.truths
    assert a.recording.tracks == b.recording.tracks
    assert a.recording.plans == b.recording.plans
    assert a.recording.events == b.recording.events
    assert (a.outcome, a.time, a.ticks, a.path_length, a.min_separation) == (
        b.outcome, b.time, b.ticks, b.path_length, b.min_separation)


def test_different_seeds_give_different_worlds(paper: Scenario) -> None:
    a = run_episode(paper, record=True)
    b = run_episode(with_overrides(paper, {"seed": paper.seed + 1}), record=True)
    assert a.recording is not None
    assert b.recording is not None
    assert a.recording.truths[0].obstacles != b.recording.truths[0].obstacles


@pytest.mark.parametrize("seed", range(6))
def test_outcome_is_one_of_three_and_figures_are_consistent(paper: Scenario, seed: int) -> None:
    scenario = with_overrides(paper, {"seed": seed, "obstacles.count": 6})
    r = run_episode(scenario, record=True)
    assert r.outcome in OUTCOMES
    assert r.recording is not None
    assert len(r.recording.truths) == r.ticks + 1
    assert r.time == pytest.approx(r.ticks * scenario.map.dt)
    assert r.time <= scenario.timeout + scenario.map.dt
    assert (r.min_separation < 0) == (r.outcome == "collision")
    assert len(r.recording.plans) == r.ticks  # one decision per frame stepped


def test_without_record_there_is_no_recording(paper: Scenario) -> None:
    assert run_episode(paper).recording is None


def test_empty_world_succeeds_in_about_path_length_over_speed(paper: Scenario) -> None:
    scenario = with_overrides(paper, {"obstacles.count": 0})
    r = run_episode(scenario, record=True)
    assert r.outcome == "success"
    ideal = scenario.path_length / scenario.planner.speed
    # Accelerating from rest at A = 2 costs about speed / (2 A) = 0.5 s over the ideal.
    assert ideal - 0.2 <= r.time <= ideal + 0.8
    assert r.path_length == pytest.approx(scenario.path_length, abs=scenario.ugv.goal_tolerance)
    assert math.isinf(r.min_separation)  # no obstacle: no gap to measure
    assert r.recording is not None
    assert all(not p.intermediate_target for p in r.recording.plans)


def test_tiny_speed_times_out(paper: Scenario) -> None:
    scenario = with_overrides(paper, {"obstacles.count": 0, "planner.speed": 0.01})
    r = run_episode(scenario, record=True)
    assert r.outcome == "timeout"
    assert r.time == pytest.approx(scenario.timeout, abs=scenario.map.dt + 1e-9)
    assert r.path_length < 0.01 * r.time + 0.05
    assert r.recording is not None
    assert EventKind.TIMEOUT in {e.kind for e in r.recording.events}


@pytest.mark.parametrize("path", [PAPER, PATROL])
def test_straight_and_paper_agree_without_obstacles(path: Path) -> None:
    base = with_overrides(load_scenario(path), {"obstacles.count": 0})
    runs = [run_episode(with_overrides(base, {"planner.name": name}), record=True)
            for name in ("paper", "straight")]
    paper_run, straight_run = runs
    assert paper_run.outcome == straight_run.outcome == "success"
    assert paper_run.recording is not None
    assert straight_run.recording is not None
    assert ([t.ugv for t in paper_run.recording.truths]
            == [t.ugv for t in straight_run.recording.truths])


def test_straight_planner_collides_where_paper_avoids(paper: Scenario) -> None:
    # Common random numbers: the same seeds, only the planner differs.
    outcomes = {name: [run_episode(with_overrides(
        paper, {"seed": s, "obstacles.count": 4, "planner.name": name})).outcome
        for s in range(20)] for name in ("paper", "straight")}
    assert outcomes["paper"].count("success") > outcomes["straight"].count("success")


def test_no_global_path_on_the_drones_map_keeps_the_time_it_waited() -> None:
    """The drone's map is only known after the survey: the episode ends then, not at 0."""
    ring = "[[7.0, 7.0], [11.0, 7.0], [11.0, 11.0], [7.0, 11.0], [7.0, 7.0]]"
    walled = parse_scenario(f"""
name = "walled"
seed = 1
waypoints = [[9.0, 9.0]]
[map]
width = 12.0
height = 12.0
[ugv]
start = [2.0, 2.0]
[uav]
mode = "survey"
hover_point = [6.0, 6.0]
altitude = 25.0
[obstacles]
count = 0
[planner]
name = "sampling"
[global_path]
enabled = true
map = "drone"
[[terrain.walls]]
points = {ring}
thickness = 0.3
""")
    result = run_episode(walled)
    assert result.outcome == "no_global_path"
    assert result.time > 0.0
    assert result.ticks > 0
    assert result.time == pytest.approx(result.ticks * 0.1)
