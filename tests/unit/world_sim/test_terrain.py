"""Static terrain in the truth: swept UGV contact, obstacles bouncing within Eqs. (3)-(4)."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.messages import EventKind, VelocityCommand
from protocol.scenario import Scenario, parse_scenario
from protocol.terrain import terrain_items
from world_sim import ObstacleField, World
from world_sim.terrain import StaticTerrain

FINE = 0.01
TERRAIN = """
[map]
width = 12.0
height = 12.0
[obstacles]
count = 6
max_speed = {speed}
max_acceleration = {accel}
[terrain.random]
coverage = 0.2
[[terrain.walls]]
points = [[3.0, 6.0], [9.0, 6.0]]
thickness = 0.1
"""




def static(s: Scenario) -> StaticTerrain:
    items = terrain_items(s.terrain, s.seed, s.map.width, s.map.height)
    return StaticTerrain(items, s.map.width, s.map.height)


def norms(a: np.ndarray) -> np.ndarray:
    return np.hypot(a[..., 0], a[..., 1])


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16), speed=st.floats(0.5, 3.0), accel=st.floats(0.5, 3.0))
def test_obstacles_keep_both_limits_and_never_enter_terrain(
    seed: int, speed: float, accel: float
) -> None:
    s = dataclasses.replace(
        parse_scenario(TERRAIN.format(speed=speed, accel=accel)
                       + "[terrain]\nclearance = 0.0\n"),
        seed=seed, ugv=Scenario().ugv, waypoints=((0.0, 0.0),))
    field = ObstacleField(s)
    times = np.arange(0.0, 40.0, FINE)
    p, v, a = field.sample(times)
    assert norms(v).max() <= speed + 1e-9  # Eq. (3)
    assert norms(a).max() <= accel + 1e-9  # Eq. (4)
    assert norms(np.diff(p, axis=0)).max() <= speed * FINE + 1e-9  # continuous
    gaps = static(s).gaps(p.reshape(-1, 2), s.obstacles.radius)
    assert gaps.min() > -1e-6  # never inside an item (nor past the border)
    bounced = sum(len(t.segments) for t in field.trajectories)
    assert bounced > 6 * 40 / 3  # more pieces than drawn segments: they do bounce


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16))
def test_obstacle_starts_are_in_free_space(seed: int) -> None:
    s = dataclasses.replace(parse_scenario(TERRAIN.format(speed=2.0, accel=2.0)
                                           + "[terrain]\nclearance = 0.0\n"),
                            seed=seed, ugv=Scenario().ugv, waypoints=((0.0, 0.0),))
    p, _ = ObstacleField(s).positions_velocities(0.0)
    assert static(s).gaps(p, s.obstacles.radius).min() > 0.0


def _drive(text: str, velocity: tuple[float, float], frames: int) -> World:
    world = World(parse_scenario(text))
    for k in range(frames):
        if world.done:
            break
        world.step(VelocityCommand(k, k * 0.1, *velocity))
    return world


def test_driving_into_a_disc_is_a_collision_naming_it() -> None:
    text = """waypoints = [[9.0, 1.0]]
[ugv]
start = [1.0, 1.0]
[obstacles]
count = 0
[[terrain.discs]]
centre = [5.0, 5.0]
radius = 0.5
[[terrain.discs]]
centre = [5.0, 1.0]
radius = 0.5
"""
    world = World(parse_scenario(text))
    events = []
    for k in range(40):
        events += world.step(VelocityCommand(k, k * 0.1, 2.0, 0.0))[1]
        if world.done:
            break
    assert str(world.outcome) == "collision"
    hit = [e for e in events if e.kind == EventKind.COLLISION]
    assert [e.terrain_id for e in hit] == ["terrain.discs[1]"]
    # the bodies met between 4.25 and 4.45 m (0.2 m frames)
    assert 4.25 - 0.2 <= world.truth.ugv.x <= 4.25 + 0.2


def test_a_thin_wall_is_caught_between_frames() -> None:
    # 3 m per frame: the centre is on either side of the wall at frame instants
    text = """waypoints = [[9.0, 1.0]]
[ugv]
start = [1.0, 1.0]
max_speed = 30.0
[obstacles]
count = 0
[[terrain.walls]]
points = [[5.5, 0.0], [5.5, 3.0]]
thickness = 0.05
"""
    world = _drive(text, (30.0, 0.0), 5)
    assert str(world.outcome) == "collision"
    assert world.tick == 2  # 1 -> 4 -> 7 crosses x = 5.5 within the second frame


def test_driving_past_terrain_is_no_collision() -> None:
    text = """waypoints = [[9.0, 1.0]]
[ugv]
start = [1.0, 1.0]
[obstacles]
count = 0
[[terrain.polygons]]
points = [[4.0, 1.3], [6.0, 1.3], [6.0, 3.0], [4.0, 3.0]]
"""
    world = _drive(text, (2.0, 0.0), 60)
    assert str(world.outcome) == "success"
