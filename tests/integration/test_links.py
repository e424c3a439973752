"""Lockstep processes with lossy, jittery, reordering links equal the in-process twin; in
realtime the links are applied on the sending side and the mission completes."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from compose.run.inprocess import run_episode
from compose.run.launcher import up
from protocol.messages import WorldTruth
from protocol.scenario import Scenario, load_scenario, with_overrides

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


def bad(link: str, delay: float, loss: float) -> dict[str, Any]:
    return {f"links.{link}.delay": delay, f"links.{link}.jitter": 0.1,
            f"links.{link}.loss": loss, f"links.{link}.burst_length": 3.0,
            f"links.{link}.reorder": True, "sensor.perception": "tracker", "seed": 1}


def perfect(scenario: Scenario, link: str) -> Scenario:
    return with_overrides(scenario, {f"links.{link}.delay": 0.0, f"links.{link}.jitter": 0.0,
                                     f"links.{link}.loss": 0.0})


@pytest.mark.parametrize(("link", "overrides"), [
    ("command", {**bad("command", 0.1, 0.3), "ugv.setpoint_timeout": 0.3}),
    ("uav_pose", bad("uav_pose", 0.2, 0.3)),
])
def test_lockstep_with_a_bad_command_or_pose_link_equals_the_in_process_twin(
        link: str, overrides: dict[str, Any], run_name: str, tmp_path: Path,
        show_logs: Callable[[Path], None]) -> None:
    scenario = with_overrides(PAPER, overrides)
    twin = run_episode(scenario, record=True)
    plain = run_episode(perfect(scenario, link), record=True)
    assert twin.recording is not None
    assert plain.recording is not None
    assert twin.links[f"links_{link}_lost"] > 0
    assert twin.links[f"links_{link}_reordered"] > 0
    assert trajectory(twin.recording.truths) != trajectory(plain.recording.truths)

    show_logs(tmp_path)
    result = up(scenario, run_name, status=None, log_dir=tmp_path, start_timeout=60.0)

    assert result.outcome == twin.outcome
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)


REALTIME = {**bad("tracks", 0.1, 0.2), **bad("command", 0.05, 0.2),
            **bad("telemetry", 0.05, 0.1), **bad("uav_pose", 0.05, 0.2),
            "timing.mode": "realtime", "obstacles.count": 3}


def test_realtime_applies_every_link_on_the_sending_side_and_completes(
        run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    show_logs(tmp_path)
    result = up(with_overrides(PAPER, REALTIME), run_name, status=None, log_dir=tmp_path,
                start_timeout=60.0)

    assert result.outcome in ("success", "collision", "timeout")
    assert result.collector.truths[-1].tick > 50
    counts = {k: v for name in ("world_sim", "uav_observer", "ugv_planner")
              for k, v in log_counts((tmp_path / f"{name}.log").read_text()).items()}
    for link in ("tracks", "command", "telemetry", "uav_pose"):
        assert counts[f"links_{link}_sent"] > 50, link
        assert counts[f"links_{link}_lost"] > 0, link
        assert counts[f"links_{link}_delivered"] < counts[f"links_{link}_sent"], link


def test_realtime_tracks_held_by_the_link_are_as_old_as_their_stamps(
        run_name: str, tmp_path: Path, show_logs: Callable[[Path], None]) -> None:
    # 0.3 s on the track link, tracks_stale 0.25 s: every track list is stale on arrival
    # by its stamp (by its arrival time it would look fresh), so the planner never drives
    scenario = with_overrides(PAPER, {"timing.mode": "realtime", "links.tracks.delay": 0.3,
                                      "timing.tracks_stale": 0.25, "obstacles.count": 0,
                                      "map.timeout_per_metre": 0.2})
    show_logs(tmp_path)
    result = up(scenario, run_name, status=None, log_dir=tmp_path, start_timeout=60.0)

    assert result.outcome == "timeout"
    assert result.collector.plans
    assert {p.case for p in result.collector.plans} == {-1}
    last = result.collector.truths[-1].ugv
    assert (last.x, last.y) == tuple(PAPER.ugv.start)
    assert "tracks stale" in (tmp_path / "ugv_planner.log").read_text()
