"""The example plug-in against the host: found by its entry point, params checked, and
a seeded in-process episode that reproduces bit for bit."""

from __future__ import annotations

import pytest
from my_planner import PotentialFieldPlanner

from compose.run.inprocess import run_episode
from protocol.errors import ScenarioError
from protocol.messages import Track, TrackList, VehicleState
from protocol.scenario import Scenario, with_overrides
from ugv_planner.registry import find_planner, make_planner

SCENARIO = with_overrides(Scenario(seed=3), {"planner.name": "potential"})


def test_found_by_its_entry_point() -> None:
    assert find_planner("potential") is PotentialFieldPlanner


def test_a_track_ahead_pushes_the_robot_sideways() -> None:
    planner = make_planner(SCENARIO)
    ahead = Track(id=7, x=1.0, y=1.2, vx=0.0, vy=0.0, covariance=(0.0,) * 16, radius=0.25)
    command, plan = planner.plan(TrackList(0, 0.0, 0, (ahead,)), VehicleState(0.5, 0.5), 0, 0.0)
    assert plan.most_critical_obstacle == 7
    assert command.vx > command.vy  # the track is up and to the left: pushed towards +x


def test_a_bad_param_is_named() -> None:
    with pytest.raises(ScenarioError, match=r"planner\.params\.influence: must be > 0"):
        make_planner(with_overrides(SCENARIO, {"planner.params.influence": -1.0}))
    with pytest.raises(ScenarioError, match=r"planner\.params\.gian: unknown key.*'gain'"):
        make_planner(with_overrides(SCENARIO, {"planner.params.gian": 1.0}))


def test_an_episode_is_seeded() -> None:
    first, second = run_episode(SCENARIO), run_episode(SCENARIO)
    assert first.outcome in ("success", "collision", "timeout")
    assert (first.outcome, first.ticks, first.path_length) == (
        second.outcome, second.ticks, second.path_length)
