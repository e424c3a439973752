"""Two runs at once on one Zenoh network do not cross-talk: each equals its in-process twin.

Both sets of processes join the same network (the test session's port), and run B's
name extends run A's (``<a>`` and ``<a>-b``), so only the key chunk ``cosim/<run>/``
keeps them apart.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from compose.run.inprocess import run_episode
from protocol.messages import WorldTruth
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
SEEDS = {"a": 4, "b": 5}
EXIT = {"success": 0, "collision": 3, "timeout": 4}


def trajectory(truths: list[WorldTruth]) -> list[tuple[Any, ...]]:
    return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy, t.obstacles) for t in truths]


def test_two_runs_on_one_network_each_match_their_own_twin(cosim: Any) -> None:
    runs = {"a": cosim.run, "b": f"{cosim.run}-b"}
    scenarios = {k: with_overrides(PAPER, {"seed": seed}) for k, seed in SEEDS.items()}
    twins = {k: run_episode(s, record=True) for k, s in scenarios.items()}
    assert trajectory(twins["a"].recording.truths) != trajectory(twins["b"].recording.truths)
    everything = cosim.tap(key_expr="cosim/**")
    taps = {k: cosim.tap(run) for k, run in runs.items()}
    lives = {k: cosim.liveliness(run) for k, run in runs.items()}
    nodes = {}
    for k, run in runs.items():
        path = cosim.scenario_file(scenarios[k], f"{k}_scenario")
        nodes[k] = [cosim.world(path, run, name=f"{k}_world_sim"),
                    cosim.observer(None, run, name=f"{k}_uav_observer"),
                    cosim.planner(None, run, name=f"{k}_ugv_planner")]
    for k in runs:
        lives[k].wait_alive(["world_sim", "uav_observer", "ugv_planner"], nodes[k])
    for run in runs.values():
        cosim.declare_tester(run)  # both episodes start now and run side by side
    for k in runs:
        assert nodes[k][0].popen.wait(60.0) == EXIT[twins[k].outcome]

    for k, other in (("a", "b"), ("b", "a")):
        twin, tap = twins[k], taps[k]
        assert trajectory(tap.truths()) == trajectory(twin.recording.truths)
        assert [(p.tick, p.case) for p in tap.plans()[:twin.ticks]] == [
            (p.tick, p.case) for p in twin.recording.plans]
        prefix = f"cosim/{runs[k]}/"
        assert all(key.startswith(prefix) for key in tap.keys_seen())
        assert not any(key.startswith(f"cosim/{runs[other]}/") for key in tap.keys_seen())
        assert nodes[k][0].counts()["setpoints"] == twin.ticks
    # the whole network carried both runs, and nothing outside their namespaces
    seen = everything.keys_seen()
    expected = {f"cosim/{run}/{key}" for run in runs.values()
                for key in ("world/truth", "world/events", "uav/tracks", "uav/mavlink",
                            "ugv/mavlink/telemetry", "ugv/mavlink/command", "ugv/plan")}
    assert seen == expected
