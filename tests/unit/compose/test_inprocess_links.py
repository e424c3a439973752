"""The in-process runner applies every link, the drone's pose link included."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.run.episode_links import LINK_COLUMNS, POSE_COLUMNS, EpisodeLinks
from compose.run.inprocess import run_episode
from compose.study.sweep import Grid, run_sweep
from protocol.messages import ObstacleTruth, TrackList, VehicleState, VelocityCommand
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


def test_a_stale_pose_misplaces_what_a_following_drone_sees() -> None:
    follow = load_scenario(ROOT / "compose" / "scenarios" / "follow-camera.toml")
    fresh = run_episode(follow)
    stale = run_episode(with_overrides(follow, {"links.uav_pose.delay": 0.5}))
    # the drone moves with the robot: a pose 0.5 s old puts the detections metres off
    assert stale.tracking["pos_rmse"] > 5 * fresh.tracking["pos_rmse"]


def test_a_hovering_drone_s_stale_pose_is_its_pose() -> None:
    scenario = with_overrides(PAPER, {"seed": 2, "sensor.perception": "tracker"})
    posed = run_episode(with_overrides(scenario, {"links.uav_pose.delay": 0.3}), True)
    plain = run_episode(scenario, True)
    assert posed.recording is not None
    assert plain.recording is not None
    # nothing is sensed until the first pose arrives (frame 3), then the same frames
    assert posed.recording.tracks[3:] != plain.recording.tracks[3:]  # 3 fewer frames seen
    assert posed.tracking["pos_rmse"] < 2 * plain.tracking["pos_rmse"]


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


def _through(links: EpisodeLinks, frames: list[tuple[float, float, float]]) -> list[object]:
    """Each frame (t, tracks' stamp, setpoint's stamp) through the three methods."""
    out: list[object] = []
    for t, tracks_t, command_t in frames:
        uav = VehicleState(1.0 + t, 2.0, -10.0, 0.5)
        ugv = VehicleState(3.0, 4.0 + t, 0.0, 0.0, 0.5)
        tracks = TrackList(tick=0, t=tracks_t, stamp_ns=0, tracks=())
        out.append(links.observe((ObstacleTruth(0, 1.0, 1.0, 0.0, 0.0, 0.25),), uav, t))
        out.append(links.plan_inputs(tracks, ugv, t))
        out.append(links.deliver_command(VelocityCommand(0, command_t, 1.0, 0.0)))
    return out


def test_perfect_links_hand_over_what_their_channels_would() -> None:
    scenario = with_overrides(PAPER, {"timing.tracks_stale": 0.25})
    # in order, a stale list, a list and a setpoint older than the ones held, a repeat
    frames = [(0.0, 0.0, 0.0), (0.1, 0.1, 0.1), (0.5, 0.1, 0.5), (0.6, 0.05, 0.4),
              (0.7, 0.7, 0.7), (0.7, 0.7, 0.7), (0.8, 0.8, 0.8)]
    direct, queued = EpisodeLinks(scenario), EpisodeLinks(scenario)
    queued._identity = False  # every message through protocol.links' channels
    got = _through(direct, frames)
    assert got == _through(queued, frames)
    assert (None, None, "tracks stale (link)") in got
    assert None in got[2::3]  # the older setpoint does not reach the autopilot
