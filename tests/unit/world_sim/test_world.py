"""World.step: frames, events (waypoints, goal, collision, timeout) and episode metrics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.messages import EventKind, VelocityCommand, WorldTruth
from protocol.scenario import MapConfig, ObstacleConfig, Scenario, UgvConfig
from world_sim import Outcome, World, closest_approach

EMPTY = ObstacleConfig(count=0)


def toward_waypoint(truth: WorldTruth, scenario: Scenario, speed: float = 2.0) -> VelocityCommand:
    gx, gy = scenario.waypoints[truth.waypoint_index]
    dx, dy = gx - truth.ugv.x, gy - truth.ugv.y
    dist = math.hypot(dx, dy)
    # slow down near the waypoint so the acceleration limit can stop the robot on it
    v = min(speed, dist)
    return VelocityCommand(truth.tick, truth.t, dx / dist * v if dist else 0.0,
                           dy / dist * v if dist else 0.0)


def run(world: World, policy: str = "waypoint", frames: int = 10_000) -> list[EventKind]:
    kinds: list[EventKind] = []
    while not world.done and world.tick < frames:
        truth = world.truth
        cmd = toward_waypoint(truth, world.scenario) if policy == "waypoint" else (
            VelocityCommand(truth.tick, truth.t, 0.0, 0.0))
        _, events = world.step(cmd)
        kinds += [e.kind for e in events]
    return kinds


def test_tick_zero_truth() -> None:
    s = Scenario(seed=4, obstacles=ObstacleConfig(count=6))
    truth = World(s).truth
    assert (truth.tick, truth.t, truth.waypoint_index) == (0, 0.0, 0)
    assert [o.id for o in truth.obstacles] == list(range(6))
    assert (truth.ugv.x, truth.ugv.y) == s.ugv.start
    assert (truth.uav.x, truth.uav.y, truth.uav.z) == (5.0, 5.0, -12.0)


def test_waypoint_sequence_then_goal() -> None:
    s = Scenario(seed=1, waypoints=((3.0, 0.0), (3.0, 3.0), (6.0, 6.0)), obstacles=EMPTY)
    world = World(s)
    events = []
    while not world.done:
        truth, new = world.step(toward_waypoint(world.truth, s))
        events += new
        assert truth.t == truth.tick * s.map.dt
    kinds = [(e.kind, e.waypoint_index) for e in events]
    assert kinds == [(EventKind.WAYPOINT_REACHED, 0), (EventKind.WAYPOINT_REACHED, 1),
                     (EventKind.WAYPOINT_REACHED, 2), (EventKind.GOAL_REACHED, 2)]
    assert world.outcome is Outcome.SUCCESS
    assert world.truth.waypoint_index == 2
    assert math.dist((world.truth.ugv.x, world.truth.ugv.y), (6.0, 6.0)) <= 0.2 + 0.2
    assert s.path_length - 0.6 <= world.path_length <= s.path_length + 0.1
    assert world.min_separation == math.inf
    with pytest.raises(RuntimeError, match="over"):
        world.step(None)


def test_timeout_when_commanding_zero() -> None:
    s = Scenario(seed=2, waypoints=((4.0, 0.0),), obstacles=EMPTY,
                 map=MapConfig(timeout_per_metre=1.0))
    world = World(s)
    kinds = run(world, policy="zero")
    assert kinds == [EventKind.TIMEOUT]
    assert world.outcome is Outcome.TIMEOUT
    assert world.tick == 40  # t = 4.0 s = timeout_per_metre * 4 m
    assert world.path_length == 0.0


def test_timeout_event_reports_the_distance_to_goal() -> None:
    s = Scenario(seed=2, waypoints=((3.0, 4.0),), obstacles=EMPTY,
                 map=MapConfig(timeout_per_metre=0.1))
    world = World(s)  # timeout 0.1 s/m * 5 m = 0.5 s: frame 5
    assert [world.step(None)[1] for _ in range(4)] == [()] * 4
    _, events = world.step(None)
    assert world.tick == 5
    assert events[0].kind is EventKind.TIMEOUT
    assert events[0].distance == 5.0


def test_collision_when_driving_into_a_near_static_obstacle() -> None:
    s = Scenario(seed=5, obstacles=ObstacleConfig(count=1, max_speed=1e-6),
                 map=MapConfig(timeout_per_metre=100.0))
    world = World(s)
    target = world.truth.obstacles[0]
    events = []
    while not world.done:
        u = world.truth.ugv
        dx, dy = target.x - u.x, target.y - u.y
        d = math.hypot(dx, dy)
        _, new = world.step(VelocityCommand(world.tick, world.t, 2 * dx / d, 2 * dy / d))
        events += new
    assert world.outcome is Outcome.COLLISION
    assert [e.kind for e in events] == [EventKind.COLLISION]
    assert events[0].obstacle_id == 0
    assert events[0].distance < 0.5
    assert world.min_separation < 0.0
    assert world.min_separation == pytest.approx(events[0].distance - 0.5)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_min_separation_is_the_brute_force_closest_approach(seed: int) -> None:
    # a parked robot at the map centre, dense obstacles: compare with every frame's check
    s = Scenario(seed=seed, waypoints=((9.0, 9.0),), ugv=UgvConfig(start=(5.0, 5.0)),
                 obstacles=ObstacleConfig(count=8, start_clearance=0.0),
                 map=MapConfig(timeout_per_metre=1.0))
    world = World(s)
    truths = [world.truth]
    while not world.done:
        truths.append(world.step(None)[0])
    z = np.array([[o.x + 1j * o.y for o in t.obstacles] for t in truths])
    robot = complex(5.0, 5.0)
    gaps = [closest_approach(robot, robot, z[k], z[k + 1]).min() - 0.5 for k in range(len(z) - 1)]
    expected = min(float(np.abs(z[0] - robot).min()) - 0.5, *gaps)
    assert world.min_separation == pytest.approx(expected, abs=1e-12)
    assert (world.outcome is Outcome.COLLISION) == (expected < 0.0)


def test_zero_obstacles_and_time_is_exact() -> None:
    s = dataclasses.replace(Scenario(seed=0), obstacles=EMPTY,
                            map=MapConfig(dt=0.1, timeout_per_metre=1.0))
    world = World(s)
    while not world.done:
        truth, _ = world.step(None)
        assert truth.t == truth.tick * 0.1
        assert truth.obstacles == ()
    assert world.outcome is Outcome.TIMEOUT
