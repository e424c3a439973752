"""The onboard range sensor: range, field of view, line of sight, [r, φ] noise, timing."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from protocol.messages import ObstacleTruth, TrackStatus, VehicleState
from protocol.scenario import OnboardConfig, Scenario, TrackerConfig
from protocol.terrain import TerrainItem, terrain_map
from uav_observer.onboard import (
    OnboardObserver,
    UgvPerception,
    onboard_visible,
    sense_onboard,
    terrain_blockers,
)

ROBOT = VehicleState(5.0, 5.0, yaw=0.0)  # heading north (+x)


def _obstacle(i: int, x: float, y: float) -> ObstacleTruth:
    return ObstacleTruth(i, x, y, 0.0, 0.0, 0.25)


def test_range_is_r_sensing_max_of_the_centre() -> None:
    near, edge, far = _obstacle(1, 8.0, 5.0), _obstacle(2, 5.0, 9.0), _obstacle(3, 9.01, 5.0)
    seen = onboard_visible((near, edge, far), ROBOT, OnboardConfig(max_range=4.0))
    assert seen.tolist() == [True, True, False]


def test_field_of_view_is_centred_on_the_heading() -> None:
    ahead, right, behind = _obstacle(1, 7.0, 5.0), _obstacle(2, 5.0, 7.0), _obstacle(3, 3.0, 5.0)
    front = OnboardConfig(field_of_view=math.pi / 2, occlusion=False)
    assert onboard_visible((ahead, right, behind), ROBOT, front).tolist() == [True, False, False]
    turned = dataclasses.replace(ROBOT, yaw=math.pi / 2)  # heading east (+y)
    assert onboard_visible((ahead, right, behind), turned, front).tolist() == [False, True, False]


def test_a_nearer_obstacle_hides_the_one_behind_it() -> None:
    front, hidden, aside = _obstacle(1, 6.5, 5.0), _obstacle(2, 8.0, 5.1), _obstacle(3, 8.0, 6.0)
    obstacles = (front, hidden, aside)
    assert onboard_visible(obstacles, ROBOT, OnboardConfig()).tolist() == [True, False, True]
    see_through = OnboardConfig(occlusion=False)
    assert onboard_visible(obstacles, ROBOT, see_through).tolist() == [True, True, True]


def test_terrain_blocks_the_line_of_sight() -> None:
    wall = TerrainItem("terrain.walls[0]", "wall", (6.0, 4.0, 6.0, 4.8), 0.1)
    blockers = terrain_blockers(terrain_map((wall,), 10.0, 10.0))
    behind_wall, clear = _obstacle(1, 8.0, 4.5), _obstacle(2, 8.0, 6.0)
    seen = onboard_visible((behind_wall, clear), ROBOT, OnboardConfig(), blockers)
    assert seen.tolist() == [False, True]
    assert terrain_blockers(terrain_map((), 10.0, 10.0)) is None


def test_detections_are_range_bearing_from_the_robot_pose() -> None:
    """Noise-free, the [r, φ] placed with the robot's pose is the obstacle's centre; with
    noise, the spread along and across the beam is σ_r and r σ_φ."""
    robot = VehicleState(5.0, 5.0, yaw=0.7)
    obstacle = (_obstacle(4, 7.0, 6.0),)
    exact = OnboardConfig(range_noise=0.0, bearing_noise=0.0, detection_probability=1.0)
    d = sense_onboard(obstacle, robot, exact, np.random.default_rng(0))
    np.testing.assert_allclose(d.positions, [[7.0, 6.0]], atol=1e-12)
    assert d.truth_ids.tolist() == [4]
    noisy = dataclasses.replace(exact, range_noise=0.05, bearing_noise=0.01)
    rng = np.random.default_rng(1)
    points = np.vstack([sense_onboard(obstacle, robot, noisy, rng).positions
                        for _ in range(4000)])
    r = np.hypot(points[:, 0] - 5.0, points[:, 1] - 5.0)
    phi = np.arctan2(points[:, 1] - 5.0, points[:, 0] - 5.0)
    assert np.std(r) == pytest.approx(0.05, rel=0.1)
    assert np.std(phi) == pytest.approx(0.01, rel=0.1)


def test_misses_follow_detection_probability() -> None:
    config = OnboardConfig(detection_probability=0.3)
    rng = np.random.default_rng(2)
    hits = sum(len(sense_onboard((_obstacle(1, 6.0, 5.0),), ROBOT, config, rng))
               for _ in range(4000))
    assert hits / 4000 == pytest.approx(0.3, abs=0.03)


def test_tracks_appear_after_the_latency_and_blind_until_then() -> None:
    scenario = Scenario(onboard=OnboardConfig(latency=0.2, platforms="onboard"))
    observer = OnboardObserver(scenario)
    obstacles = (_obstacle(1, 6.0, 5.0),)
    lists = [observer.update(obstacles, ROBOT, k, round(k * 0.1, 10)) for k in range(6)]
    assert [tl.blind for tl in lists] == [True, True, False, False, False, False]
    assert lists[2].source_t == 0.0
    assert lists[5].source_t == pytest.approx(0.3)
    assert {k.id for k in lists[-1].tracks} == {1}  # confirmed after three hits


def test_fused_perception_holds_the_drone_track_beyond_onboard_range() -> None:
    """The drone's far track passes into the fused list; onboard-only cannot see it."""
    from protocol.messages import Track, TrackList

    far = Track(9, 9.5, 9.5, 0.0, 0.0, tuple(np.eye(4).reshape(16) * 0.01), 0.25)
    drone = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(far,), source_t=0.0)
    obstacles = (_obstacle(9, 9.5, 9.5),)
    for platforms, ids in (("fused", {9}), ("onboard", set())):
        s = Scenario(onboard=OnboardConfig(platforms=platforms, perception="ideal"))
        got = UgvPerception(s).update(drone, obstacles, ROBOT, 0, 0.0)
        assert {k.id for k in got.tracks} == ids, platforms


@pytest.mark.parametrize(("hits", "window", "confirmed_from"), [(3, 5, 2), (2, 3, 1), (1, 1, 0)])
def test_the_onboard_tracker_has_its_own_confirmation(hits: int, window: int,
                                                      confirmed_from: int) -> None:
    """``onboard.tracker.confirm_*`` set the onboard M-of-N; the drone's stays 3 of 5."""
    own = TrackerConfig(confirm_hits=hits, confirm_window=window)
    scenario = Scenario(onboard=OnboardConfig(latency=0.0, platforms="onboard",
                                              detection_probability=1.0, tracker=own))
    observer = OnboardObserver(scenario)
    obstacles = (_obstacle(1, 6.0, 5.0),)
    seen = [bool(observer.update(obstacles, ROBOT, k, round(k * 0.1, 10)).tracks)
            for k in range(4)]
    assert seen == [k >= confirmed_from for k in range(4)]
    assert scenario.tracker.confirm_hits == 3


def _fused_after_one_onboard_hit(fuse_tentative: bool) -> tuple[float, float, TrackStatus]:
    """A confirmed drone track 0.4 m off an obstacle the robot has seen once."""
    from protocol.messages import Track, TrackList

    off = Track(9, 6.4, 5.0, 0.0, 0.0, tuple(np.eye(4).reshape(16) * 0.04), 0.25)
    drone = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(off,), source_t=0.0)
    s = Scenario(onboard=OnboardConfig(platforms="fused", latency=0.0, range_noise=0.0,
                                       bearing_noise=0.0, detection_probability=1.0,
                                       fuse_tentative=fuse_tentative))
    got = UgvPerception(s).update(drone, (_obstacle(1, 6.0, 5.0),), ROBOT, 0, 0.0)
    (track,) = got.tracks
    return track.x, track.y, track.status


def test_a_tentative_onboard_track_sharpens_a_confirmed_drone_track() -> None:
    """With ``fuse_tentative`` the robot's first hit pulls the drone's track to it at
    once; without, the drone's position stands until the onboard track is confirmed."""
    x, _, status = _fused_after_one_onboard_hit(fuse_tentative=True)
    assert abs(x - 6.0) < 0.05
    assert status is TrackStatus.CONFIRMED
    x, _, status = _fused_after_one_onboard_hit(fuse_tentative=False)
    assert x == 6.4
    assert status is TrackStatus.CONFIRMED


def test_an_unmatched_tentative_onboard_track_stays_tentative() -> None:
    """Fused in, but not confirmed: planners ignore it until the robot's own M of N."""
    from protocol.messages import TrackList

    s = Scenario(onboard=OnboardConfig(platforms="fused", latency=0.0,
                                       fuse_tentative=True, detection_probability=1.0))
    empty = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), source_t=0.0)
    got = UgvPerception(s).update(empty, (_obstacle(1, 6.0, 5.0),), ROBOT, 0, 0.0)
    assert [k.status for k in got.tracks] == [TrackStatus.TENTATIVE]
