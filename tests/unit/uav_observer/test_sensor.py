"""Sensor model: footprint, p_d, clutter, noise, rate, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol.messages import ObstacleTruth, VehicleState
from protocol.scenario import SensorConfig
from uav_observer.footprint import Disc, Footprint, Square
from uav_observer.sensor import footprint_of, sense, sensor_fires

UAV = VehicleState(x=5.0, y=5.0, z=-12.0)


def grid_obstacles(n_side: int, spacing: float, centre: tuple[float, float]) -> tuple[
        ObstacleTruth, ...]:
    offsets = (np.arange(n_side) - (n_side - 1) / 2) * spacing
    return tuple(
        ObstacleTruth(i * n_side + j, centre[0] + dx, centre[1] + dy, 0.0, 0.0, 0.25)
        for i, dx in enumerate(offsets) for j, dy in enumerate(offsets)
    )


def test_circle_footprint_sees_only_obstacles_inside() -> None:
    config = SensorConfig(sensing_radius=3.0, position_noise=0.0, detection_probability=1.0,
                          clutter_rate=0.0)
    obstacles = grid_obstacles(11, 1.0, (5.0, 5.0))
    detections, _ = sense(obstacles, UAV, config, np.random.default_rng(0), 0.25)
    inside = {o.id for o in obstacles if math.hypot(o.x - 5.0, o.y - 5.0) <= 3.0}
    assert set(detections.truth_ids.tolist()) == inside
    assert len(inside) == 29


def test_camera_footprint_is_a_square_turned_by_yaw() -> None:
    config = SensorConfig(footprint="camera", field_of_view=math.pi / 2)
    uav = VehicleState(x=0.0, y=0.0, z=-2.0, yaw=math.pi / 4)
    footprint = footprint_of(config, uav)
    # half-side = altitude * tan(fov / 2) = 2 * tan(45 deg) = 2
    assert isinstance(footprint, Square)
    assert footprint.half_side == pytest.approx(2.0)
    # corners of the turned square lie on the axes at 2 sqrt(2); an unturned corner is out
    inside = footprint.contains(np.array([[2.8, 0.0], [0.0, -2.8], [1.9, 1.9], [0.0, 0.0]]))
    assert inside.tolist() == [True, True, False, True]


def test_camera_footprint_is_empty_on_the_ground() -> None:
    footprint = footprint_of(SensorConfig(footprint="camera", clutter_rate=5.0),
                             VehicleState(x=0.0, y=0.0, z=0.0))
    assert footprint.area == 0.0
    detections, _ = sense(grid_obstacles(3, 0.1, (0.0, 0.0)), VehicleState(x=0.0, y=0.0),
                          SensorConfig(footprint="camera", clutter_rate=5.0),
                          np.random.default_rng(0), 0.25)
    assert len(detections) == 1  # only an obstacle exactly under the drone


@pytest.mark.parametrize("footprint", [Disc(1.0, 2.0, 3.0),
                                       Square(1.0, 2.0, 3.0, 0.7)])
def test_clutter_is_uniform_inside_the_footprint(footprint: Footprint) -> None:
    points = footprint.sample(np.random.default_rng(1), 20_000)
    assert footprint.contains(points).all()
    # uniform: the inner disc of half the size holds its share of the area
    inner = np.hypot(points[:, 0] - 1.0, points[:, 1] - 2.0) <= 1.5
    share = math.pi * 1.5**2 / footprint.area
    assert inner.mean() == pytest.approx(share, abs=0.015)


def test_detection_fraction_is_p_d() -> None:
    config = SensorConfig(sensing_radius=20.0, detection_probability=0.7, clutter_rate=0.0)
    obstacles = grid_obstacles(30, 0.5, (5.0, 5.0))
    rng = np.random.default_rng(2)
    counts = [len(sense(obstacles, UAV, config, rng, 0.25)[0]) for _ in range(20)]
    assert np.mean(counts) / len(obstacles) == pytest.approx(0.7, abs=0.01)


def test_clutter_count_is_poisson_with_the_rate() -> None:
    config = SensorConfig(clutter_rate=3.0)
    rng = np.random.default_rng(3)
    frames = [sense((), UAV, config, rng, 0.25)[0] for _ in range(2000)]
    counts = np.array([len(f) for f in frames])
    assert counts.mean() == pytest.approx(3.0, abs=0.15)
    assert counts.var() == pytest.approx(3.0, rel=0.15)
    assert all((f.truth_ids == -1).all() for f in frames)
    assert all((f.radii == 0.25).all() for f in frames)


def test_position_and_radius_noise_have_the_configured_spread() -> None:
    config = SensorConfig(sensing_radius=20.0, position_noise=0.1, radius_noise=0.02,
                          detection_probability=1.0, clutter_rate=0.0)
    obstacles = grid_obstacles(20, 0.5, (5.0, 5.0))
    truth = {o.id: o for o in obstacles}
    rng = np.random.default_rng(4)
    errors, radius_errors = [], []
    for _ in range(10):
        d, _ = sense(obstacles, UAV, config, rng, 0.25)
        xy = np.array([(truth[i].x, truth[i].y) for i in d.truth_ids.tolist()])
        errors.append(d.positions - xy)
        radius_errors.append(d.radii - 0.25)
    e = np.concatenate(errors)
    assert abs(e.mean()) < 0.005
    assert e.std() == pytest.approx(0.1, rel=0.05)
    assert np.concatenate(radius_errors).std() == pytest.approx(0.02, rel=0.05)


def test_zero_radius_noise_reports_the_true_radius() -> None:
    obstacles = (ObstacleTruth(7, 5.0, 5.0, 0.0, 0.0, 0.4),)
    d, _ = sense(obstacles, UAV, SensorConfig(detection_probability=1.0, clutter_rate=0.0),
                 np.random.default_rng(5), 0.25)
    assert d.radii.tolist() == [0.4]
    assert d.truth_ids.tolist() == [7]


def test_same_seed_same_detections_other_seed_other_detections() -> None:
    config = SensorConfig(clutter_rate=2.0)
    obstacles = grid_obstacles(5, 1.0, (5.0, 5.0))

    def run(seed: int) -> list[np.ndarray]:
        rng = np.random.default_rng([seed, 1])
        return [sense(obstacles, UAV, config, rng, 0.25)[0].positions for _ in range(5)]

    a, b, c = run(11), run(11), run(12)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(x.shape == y.shape and np.array_equal(x, y)
                   for x, y in zip(a, c, strict=True))


def test_one_obstacle_draws_do_not_depend_on_where_the_others_are() -> None:
    config = SensorConfig(sensing_radius=2.0, clutter_rate=0.0, position_noise=0.1)
    near = ObstacleTruth(0, 5.0, 5.0, 0.0, 0.0, 0.25)
    seen = ObstacleTruth(1, 5.5, 5.0, 0.0, 0.0, 0.25)
    far = ObstacleTruth(1, 50.0, 5.0, 0.0, 0.0, 0.25)
    a, _ = sense((near, seen), UAV, config, np.random.default_rng(6), 0.25)
    b, _ = sense((near, far), UAV, config, np.random.default_rng(6), 0.25)
    assert np.array_equal(a.positions[a.truth_ids == 0], b.positions[b.truth_ids == 0])


@pytest.mark.parametrize(("rate", "expected"), [
    (10.0, list(range(12))),
    (5.0, [0, 2, 4, 6, 8, 10]),
    (3.0, [0, 4, 7, 10]),   # due at 0, 1/3, 2/3, 1 s -> first frame at or after
    (20.0, list(range(12))),  # faster than the world: once per world frame
    (1.0, [0, 10]),
])
def test_sensor_fires_when_a_period_has_elapsed(rate: float, expected: list[int]) -> None:
    assert [k for k in range(12) if sensor_fires(k, 0.1, rate)] == expected


def test_sensor_never_fires_before_the_start() -> None:
    assert not sensor_fires(-1, 0.1, 10.0)
