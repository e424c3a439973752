"""The planar lidar: beams against discs and terrain, per-beam draws, clustering."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from compose.run.inprocess import run_episode
from protocol.messages import ObstacleTruth, VehicleState
from protocol.scenario import OnboardConfig, Scenario, load_scenario, with_overrides
from protocol.terrain import TerrainItem, terrain_map
from uav_observer.lidar import TERRAIN, beam_angles, cluster_returns, lidar_scan, sense_lidar
from uav_observer.onboard import terrain_blockers

ROBOT = VehicleState(5.0, 5.0, yaw=0.0)  # heading north (+x)
EXACT = OnboardConfig(model="lidar", range_noise=0.0, detection_probability=1.0)


def _obstacle(i: int, x: float, y: float, radius: float = 0.25) -> ObstacleTruth:
    return ObstacleTruth(i, x, y, 0.0, 0.0, radius)


def _sense(obstacles: tuple[ObstacleTruth, ...], config: OnboardConfig = EXACT,
           robot: VehicleState = ROBOT, seed: int = 0,
           terrain: tuple[TerrainItem, ...] = ()) -> tuple[list[int], np.ndarray, np.ndarray]:
    blockers = terrain_blockers(terrain_map(terrain, 10.0, 10.0))
    d = sense_lidar(obstacles, robot, config, np.random.default_rng(seed), blockers)
    return d.truth_ids.tolist(), d.positions, d.radii


def test_beams_split_the_field_of_view_evenly_around_the_heading() -> None:
    front = beam_angles(OnboardConfig(beams=4, field_of_view=math.pi))
    assert front.tolist() == pytest.approx([-3 * math.pi / 8, -math.pi / 8, math.pi / 8,
                                            3 * math.pi / 8])


def test_the_first_surface_along_a_beam_is_the_near_side_of_the_disc() -> None:
    scan = lidar_scan((_obstacle(1, 7.0, 5.0, 0.5),), ROBOT,
                      dataclasses.replace(EXACT, beams=2, field_of_view=2e-6))
    assert scan.ranges.tolist() == pytest.approx([1.5, 1.5], abs=1e-5)
    assert scan.hits.tolist() == [1, 1]


def test_a_disc_becomes_one_detection_at_its_centre_with_about_its_radius() -> None:
    ids, centres, radii = _sense((_obstacle(3, 7.0, 5.6),))
    assert ids == [3]
    assert math.dist(centres[0], (7.0, 5.6)) < 0.05
    assert 0.15 < radii[0] <= 0.3


def test_a_nearer_disc_hides_the_one_behind_it_and_range_ends_the_scan() -> None:
    near, hidden, far = _obstacle(1, 7.0, 5.0), _obstacle(2, 8.5, 5.0), _obstacle(3, 5.0, 9.5)
    assert _sense((near, hidden, far))[0] == [1]


def test_terrain_stops_beams_and_makes_no_detection() -> None:
    wall = TerrainItem("terrain.walls[0]", "wall", (6.0, 4.0, 6.0, 6.0), 0.1)
    behind = _obstacle(1, 7.5, 5.0)
    assert _sense((behind,))[0] == [1]
    assert _sense((behind,), terrain=(wall,))[0] == []
    blockers = terrain_blockers(terrain_map((wall,), 10.0, 10.0))
    scan = lidar_scan((behind,), ROBOT, EXACT, blockers)
    ahead = np.abs(scan.angles) < 0.1
    # the wall's face is 0.9 m ahead: a beam at angle a meets it at 0.9 / cos(a)
    assert scan.ranges[ahead] == pytest.approx(0.9 / np.cos(scan.angles[ahead]), abs=1e-6)
    assert set(scan.hits[ahead].tolist()) == {TERRAIN}


def test_two_discs_apart_are_two_clusters_and_the_seam_joins_one() -> None:
    assert sorted(_sense((_obstacle(1, 7.0, 4.0), _obstacle(2, 7.0, 6.0)))[0]) == [1, 2]
    # straight behind: its returns sit at both ends of the beam order, all round
    assert _sense((_obstacle(4, 3.0, 5.0),))[0] == [4]
    points = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 0.0], [0.0, 0.05]])
    assert cluster_returns(points, 0.2, all_round=True).tolist() == [0, 0, 1, 0]
    assert cluster_returns(points, 0.2, all_round=False).tolist() == [0, 0, 1, 2]


def test_every_beam_draws_the_same_whatever_the_scene() -> None:
    """Two draws per beam, returned or not: the stream after a frame is the same with
    or without obstacles, so what is in view never shifts later frames' noise."""
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    sense_lidar((), ROBOT, OnboardConfig(model="lidar"), a)
    sense_lidar((_obstacle(1, 7.0, 5.0),), ROBOT, OnboardConfig(model="lidar"), b)
    assert a.random() == b.random()


def test_misses_and_noise_follow_the_settings() -> None:
    obstacle = (_obstacle(1, 7.0, 5.0),)
    assert _sense(obstacle, dataclasses.replace(EXACT, detection_probability=0.0))[0] == []
    noisy = dataclasses.replace(EXACT, range_noise=0.05)
    centres = [_sense(obstacle, noisy, seed=s)[1][0] for s in range(20)]
    assert len({tuple(c) for c in centres}) == 20
    assert all(math.dist(c, (7.0, 5.0)) < 0.3 for c in centres)


def test_a_lidar_episode_is_seeded_and_not_the_centre_sensor() -> None:
    from pathlib import Path

    paper = load_scenario(Path(__file__).resolve().parents[3] / "compose" / "scenarios"
                          / "paper.toml")
    base: Scenario = with_overrides(paper, {"seed": 3, "obstacles.count": 6,
                                            "onboard.platforms": "onboard"})
    lidar = with_overrides(base, {"onboard.model": "lidar"})
    a, b, c = (run_episode(s, record=True) for s in (lidar, lidar, base))
    assert a.recording is not None
    assert b.recording is not None
    assert c.recording is not None
    assert [p.vx for p in a.recording.plans] == [p.vx for p in b.recording.plans]
    assert [p.vx for p in a.recording.plans] != [p.vx for p in c.recording.plans]
