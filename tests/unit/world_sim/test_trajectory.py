"""Obstacle trajectories: Eqs. (3)-(4) everywhere, mirrored in the map, seeded (Sec. II-B)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.errors import ScenarioError
from protocol.messages import VelocityCommand
from protocol.scenario import MapConfig, ObstacleConfig, PlannerConfig, Scenario, SensorConfig
from world_sim import ObstacleField, World, mirror

DT = 0.1
HORIZON = 120.0
FINE = DT / 10


def scenario(seed: int, count: int = 5, speed: float = 2.0, accel: float = 2.0,
             width: float = 10.0, height: float = 10.0) -> Scenario:
    return Scenario(seed=seed, waypoints=((width, height),),
                    map=MapConfig(width=width, height=height, dt=DT),
                    obstacles=ObstacleConfig(count=count, max_speed=speed, max_acceleration=accel))


def norms(a: np.ndarray) -> np.ndarray:
    return np.hypot(a[..., 0], a[..., 1])


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), speed=st.floats(0.2, 3.0), accel=st.floats(0.2, 3.0),
       width=st.floats(3.0, 20.0))
def test_limits_hold_on_a_fine_grid_over_a_long_horizon(
    seed: int, speed: float, accel: float, width: float
) -> None:
    field = ObstacleField(scenario(seed, 4, speed, accel, width, 10.0))
    times = np.arange(0.0, HORIZON, FINE)
    p, v, a = field.sample(times)
    assert norms(v).max() <= speed + 1e-9  # Eq. (3)
    assert norms(a).max() <= accel + 1e-9  # Eq. (4), analytic
    assert (p >= field.lo - 1e-9).all()
    assert (p <= field.hi + 1e-9).all()
    # continuity: no jump longer than the speed limit allows
    assert norms(np.diff(p, axis=0)).max() <= speed * FINE + 1e-9


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_finite_differences_away_from_bounces(seed: int) -> None:
    field = ObstacleField(scenario(seed, 5))
    times = np.arange(0.0, HORIZON, FINE)
    free, _, _ = field.free_sample(times)
    p, _, _ = field.sample(times)
    leg = np.floor((free - field.lo) / (field.hi - field.lo))  # which mirrored leg
    same = ((leg[:-2] == leg[1:-1]) & (leg[1:-1] == leg[2:])).all(axis=-1)  # (K-2, n)
    assert same.mean() > 0.9  # most samples are away from a bounce
    first = norms(np.diff(p, axis=0)) / FINE
    second = norms(p[2:] - 2.0 * p[1:-1] + p[:-2]) / FINE**2
    assert first.max() <= 2.0 + 1e-6
    assert second[same].max() <= 2.0 + 1e-6


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_segments_chain_within_both_limits(seed: int) -> None:
    field = ObstacleField(scenario(seed, 3, speed=1.5, accel=0.5))
    field.sample([60.0])
    for trajectory in field.trajectories:
        segments = trajectory.segments
        assert len(segments) > 5
        for prev, nxt in zip(segments, segments[1:], strict=False):
            assert nxt.t0 == prev.t1
            np.testing.assert_array_equal(nxt.p0, prev.p1)
            np.testing.assert_array_equal(nxt.v0, prev.v1)
        for g in segments:
            assert g.t1 - g.t0 >= 1.0
            assert np.hypot(*g.v0) <= 1.5
            assert np.hypot(*g.v1) <= 1.5
            assert np.hypot(*g.a) <= 0.5 + 1e-12
            np.testing.assert_allclose(g.v0 + g.a * (g.t1 - g.t0), g.v1, atol=1e-12)


def test_mirror_reflects_position_and_flips_velocity() -> None:
    lo, hi = np.array([1.0, 1.0]), np.array([3.0, 5.0])
    p = np.array([[3.5, 2.0], [0.5, 9.5], [7.5, 4.0]])
    v = np.array([[1.0, 1.0], [-1.0, 1.0], [1.0, -1.0]])
    folded, fv, fa = mirror(p, v, v, lo, hi)
    # x: 3.5 bounces off 3; 0.5 off 1; 7.5 off 3 then 1 then 3. y: 9.5 off 5 then 1
    np.testing.assert_allclose(folded, [[2.5, 2.0], [1.5, 1.5], [2.5, 4.0]])
    np.testing.assert_array_equal(fv, [[-1.0, 1.0], [1.0, 1.0], [-1.0, -1.0]])
    np.testing.assert_array_equal(fa, fv)


def test_same_seed_same_motion_whatever_the_query_order() -> None:
    times = np.arange(0.0, 50.0, 0.05)
    fresh = ObstacleField(scenario(7)).sample(times)
    lazy = ObstacleField(scenario(7))
    lazy.positions_velocities(49.0)  # draw far ahead first
    backwards = [lazy.sample(times[i : i + 100]) for i in range(0, times.size, 100)][::-1]
    again = tuple(np.concatenate(parts[::-1]) for parts in zip(*backwards, strict=True))
    for x, y in zip(fresh, again, strict=True):
        np.testing.assert_array_equal(x, y)
    other = ObstacleField(scenario(8)).sample(times)
    assert not np.array_equal(fresh[0], other[0])


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), small=st.integers(1, 4), extra=st.integers(1, 6))
def test_shared_ids_move_the_same_whatever_the_count(seed: int, small: int, extra: int) -> None:
    times = np.arange(0.0, 30.0, DT)
    few = ObstacleField(scenario(seed, small)).sample(times)
    many = ObstacleField(scenario(seed, small + extra)).sample(times)
    for x, y in zip(few, many, strict=True):
        np.testing.assert_array_equal(x, y[:, :small])


def test_motion_ignores_robot_planner_and_sensor() -> None:
    base = scenario(3)
    other = dataclasses.replace(base, planner=PlannerConfig(params={"critical_radius": 5.0}),
                                sensor=SensorConfig(position_noise=0.5, clutter_rate=3.0))
    rng = np.random.default_rng(0)
    runs = []
    for s, drive in ((base, "none"), (base, "random"), (other, "random")):
        world, rows = World(s), []
        while not world.done and world.tick < 120:
            rows.append(world.truth.obstacles)
            cmd = None if drive == "none" else VelocityCommand(world.tick, world.t,
                                                               *rng.uniform(-2, 2, 2))
            world.step(cmd)
        runs.append(rows)
    shortest = min(len(r) for r in runs)
    assert shortest > 10
    assert runs[0][:shortest] == runs[1][:shortest] == runs[2][:shortest]
    field = ObstacleField(base)
    p, v, _ = field.sample(np.arange(shortest) * DT)
    got = np.array([[[o.x, o.y, o.vx, o.vy] for o in frame] for frame in runs[0][:shortest]])
    np.testing.assert_array_equal(got, np.concatenate((p, v), axis=-1))


def test_global_numpy_random_state_is_untouched() -> None:
    before = np.random.get_state()[1].copy()  # type: ignore[index]
    ObstacleField(scenario(11, 8)).sample(np.arange(0.0, 20.0, 0.1))
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # type: ignore[index]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_starts_keep_clear_of_the_robot_start_and_every_waypoint(seed: int) -> None:
    s = dataclasses.replace(scenario(seed, 10), waypoints=((5.0, 5.0), (10.0, 10.0)))
    start, _ = ObstacleField(s).positions_velocities(0.0)
    need = s.obstacles.start_clearance + s.ugv.radius + s.obstacles.radius
    for point in ((0.0, 0.0), (5.0, 5.0), (10.0, 10.0)):
        assert norms(start - np.array(point)).min() >= need


def test_impossible_clearance_names_the_key() -> None:
    s = dataclasses.replace(scenario(1), obstacles=ObstacleConfig(start_clearance=20.0))
    with pytest.raises(ScenarioError, match="obstacles.start_clearance"):
        ObstacleField(s)


def test_negative_times_are_rejected() -> None:
    with pytest.raises(ValueError, match=">= 0"):
        ObstacleField(scenario(1)).sample([-0.1])
