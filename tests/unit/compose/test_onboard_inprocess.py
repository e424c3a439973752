"""The robot's own perception in the in-process loop (``onboard.platforms``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.run.inprocess import run_episode
from protocol.scenario import Scenario, load_scenario, with_overrides
from ugv_planner.paper_params import PaperParams

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"
R_CA = PaperParams().critical_radius


def _paper(seed: int, **overrides: object) -> Scenario:
    return with_overrides(load_scenario(PAPER), {"seed": seed, "obstacles.count": 10,
                                                 **overrides})


def _onboard_at(max_range: float, seed: int) -> Scenario:
    return _paper(seed, **{"onboard.platforms": "onboard", "onboard.perception": "ideal",
                           "onboard.occlusion": False, "onboard.max_range": max_range})


def _decisions(scenario: Scenario) -> list[tuple[float, float, int, int]]:
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    return [(p.vx, p.vy, p.case, p.most_critical_obstacle) for p in result.recording.plans]


@pytest.mark.parametrize("seed", range(4))
def test_onboard_at_r_ca_sees_exactly_the_critical_area(seed: int) -> None:
    """The paper's premise: a circular sensing region of r_sensing^max = r_ca gives the
    planner every obstacle of its critical area, so the paper planner decides exactly as
    it does when it sees the whole map; one a little shorter does not."""
    full = _decisions(_paper(seed))
    assert _decisions(_onboard_at(R_CA, seed)) == full


def test_a_range_short_of_r_ca_changes_the_decisions() -> None:
    changed = [_decisions(_onboard_at(R_CA - 0.5, seed)) != _decisions(_paper(seed))
               for seed in range(4)]
    assert any(changed)


def test_drone_only_is_the_default_and_never_builds_the_onboard_sensor() -> None:
    scenario = _paper(3)
    assert scenario.onboard.platforms == "drone"
    a, b = run_episode(scenario), run_episode(_paper(3, **{"onboard.max_range": 1.0}))
    assert (a.outcome, a.ticks, a.path_length) == (b.outcome, b.ticks, b.path_length)


def test_fused_runs_are_seeded() -> None:
    fused = _paper(1, **{"onboard.platforms": "fused", "sensor.perception": "tracker"})
    a, b = run_episode(fused), run_episode(fused)
    assert (a.outcome, a.ticks, a.path_length) == (b.outcome, b.ticks, b.path_length)
