"""Lockstep processes with a lossy, jittery, reordering track link equal the in-process twin."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from compose.inprocess import run_episode
from compose.launcher import up
from protocol.messages import WorldTruth
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
BAD_LINK = {"links.tracks.delay": 0.1, "links.tracks.jitter": 0.1, "links.tracks.loss": 0.2,
            "links.tracks.burst_length": 3.0, "links.tracks.reorder": True,
            "links.telemetry.loss": 0.1, "timing.tracks_stale": 0.3,
            "sensor.perception": "tracker", "seed": 1}


def trajectory(truths: list[WorldTruth]) -> list[tuple[Any, ...]]:
    return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy) for t in truths]


def test_lockstep_with_a_bad_track_link_equals_the_in_process_twin(
        run_name: str, tmp_path: Path, show_logs: Callable[[Path], None]) -> None:
    scenario = with_overrides(PAPER, BAD_LINK)
    twin = run_episode(scenario, record=True)
    perfect = run_episode(with_overrides(scenario, {"links.tracks.loss": 0.0,
                                                    "links.tracks.delay": 0.0,
                                                    "links.tracks.jitter": 0.0,
                                                    "links.telemetry.loss": 0.0}), record=True)
    assert twin.recording is not None
    assert perfect.recording is not None
    # the link changes the episode: lost, reordered messages and failsafe stops
    assert twin.links["links_tracks_lost"] > 0
    assert twin.links["links_tracks_reordered"] > 0
    assert trajectory(twin.recording.truths) != trajectory(perfect.recording.truths)
    stops = [p.tick for p in twin.recording.plans if p.case == -1]
    assert stops

    show_logs(tmp_path)
    result = up(scenario, run_name, status=None, log_dir=tmp_path, start_timeout=60.0)

    assert result.outcome == twin.outcome
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
    frames = twin.ticks
    assert [p.tick for p in result.collector.plans[:frames] if p.case == -1] == stops
