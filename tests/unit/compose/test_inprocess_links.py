"""The in-process runner applies every link, the drone's pose link included."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.episode_links import LINK_COLUMNS, POSE_COLUMNS
from compose.inprocess import run_episode
from compose.sweep import Grid, run_sweep
from protocol.scenario import Scenario, load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
POSE_LINK = {"links.uav_pose.delay": 0.3, "links.uav_pose.jitter": 0.2,
             "links.uav_pose.loss": 0.3, "links.uav_pose.burst_length": 3.0,
             "links.uav_pose.reorder": True}


@pytest.fixture(scope="module")
def tracked() -> Scenario:
    return with_overrides(PAPER, {"sensor.perception": "tracker", "seed": 2})


def test_a_bad_pose_link_changes_what_the_tracker_sees_deterministically(
        tracked: Scenario) -> None:
    scenario = with_overrides(tracked, POSE_LINK)
    a, b = run_episode(scenario, record=True), run_episode(scenario, record=True)
    plain = run_episode(tracked, record=True)
    assert a.recording is not None
    assert b.recording is not None
    assert plain.recording is not None
    assert a.recording.tracks == b.recording.tracks
    assert a.links == b.links
    assert a.recording.tracks != plain.recording.tracks
    assert a.links["links_uav_pose_lost"] > 0
    assert a.links["links_uav_pose_reordered"] > 0
    # frame 0's pose arrives 0.3 s late at the earliest: no sensor frame before then
    assert all(not t.tracks for t in a.recording.tracks[:3])
    assert set(a.links) == set(LINK_COLUMNS + POSE_COLUMNS)


def test_ideal_perception_does_not_use_the_pose() -> None:
    scenario = with_overrides(PAPER, {"seed": 2})
    plain, posed = run_episode(scenario, True), run_episode(with_overrides(scenario, POSE_LINK),
                                                            True)
    assert plain.recording is not None
    assert posed.recording is not None
    assert posed.recording.truths == plain.recording.truths


def test_a_lossy_command_link_holds_the_setpoint_then_brakes() -> None:
    scenario = with_overrides(PAPER, {"seed": 2, "links.command.loss": 0.5,
                                      "links.command.burst_length": 20.0,
                                      "ugv.setpoint_timeout": 0.3})
    plain, lossy = run_episode(with_overrides(PAPER, {"seed": 2}), True), run_episode(
        scenario, True)
    assert lossy.links["links_command_lost"] > 0
    assert lossy.recording is not None
    assert plain.recording is not None
    assert lossy.recording.truths != plain.recording.truths
    assert "links_uav_pose_lost" not in lossy.links  # a perfect pose link adds no columns


def test_a_sweep_over_the_pose_link_has_its_columns(tmp_path: Path) -> None:
    base = with_overrides(PAPER, {"obstacles.count": 3, "sensor.perception": "tracker"})
    rows = run_sweep(base, Grid((("links.uav_pose.loss", (0.0, 0.4)),)), 2, tmp_path,
                     workers=1)
    assert [r["links_uav_pose_lost"] for r in rows[:2]] == ["0", "0"]
    assert sum(int(r["links_uav_pose_lost"]) for r in rows[2:]) > 0
    header = (tmp_path / "episodes.csv").read_text().splitlines()[0].split(",")
    assert header[-6:] == LINK_COLUMNS[-3:] + POSE_COLUMNS
