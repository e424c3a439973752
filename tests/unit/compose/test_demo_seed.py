"""What ``cosim demo`` says about its default seed holds (in-process equals lockstep)."""

from __future__ import annotations

from pathlib import Path

from compose.cli.overrides import apply_overrides
from compose.cli.up import DEMO_SEED
from compose.run.inprocess import run_episode
from protocol.scenario import load_scenario

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"
TRACKER = 'sensor.perception="tracker"'


def test_the_demo_seed_detours_and_succeeds_where_straight_collides() -> None:
    demo = apply_overrides(load_scenario(PAPER), [TRACKER], DEMO_SEED)
    result = run_episode(demo, record=True)
    assert result.recording is not None
    assert (result.outcome, round(result.time, 1)) == ("success", 9.0)
    assert sum(len(p.intermediate_target) == 2 for p in result.recording.plans) >= 5
    straight = run_episode(apply_overrides(demo, ["planner.name=straight"]))
    assert (straight.outcome, round(straight.time, 1)) == ("collision", 3.6)
    seed_2 = run_episode(apply_overrides(demo, [], 2))
    assert seed_2.outcome == "collision"
