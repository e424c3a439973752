"""world_sim.fleet_world: each UGV obeys its own setpoints, robot–robot contact is judged
swept and is a collision of both, a finished robot stays a body, drones sense the robots."""

from __future__ import annotations

import pytest

from protocol.messages import VelocityCommand
from protocol.scenario import Scenario, parse_scenario
from uav_observer import make_observer
from world_sim.fleet_world import FleetWorld

FAST = """
[map]
dt = 0.1
[ugv]
max_speed = 20.0
[obstacles]
count = 0
[[ugvs]]
id = "a"
start = [4.0, 5.0]
goal = [10.0, 5.0]
[[ugvs]]
id = "b"
start = [6.0, 5.0]
goal = [0.0, 5.0]
"""


def _go(vx: float, vy: float = 0.0) -> VelocityCommand:
    return VelocityCommand(0, 0.0, vx, vy)


def test_robots_that_pass_through_each_other_within_a_frame_both_collide() -> None:
    world = FleetWorld(parse_scenario(FAST))
    truth, events = world.step([_go(15.0), _go(-15.0)])
    # at the frame's end they are 1 m apart (> 0.5 m of radii): only the swept check sees it
    a, b = truth.ugvs
    assert abs(a.x - b.x) == pytest.approx(1.0)
    assert world.outcomes == ("collision", "collision")
    assert world.collided_with == ["robot", "robot"]
    assert sorted(i for i, e in events if e.kind == "collision") == [0, 1]
    assert world.done


def test_robots_that_keep_apart_do_not_collide() -> None:
    world = FleetWorld(parse_scenario(FAST))
    world.step([_go(0.0, 15.0), _go(0.0, -15.0)])
    assert world.outcomes == (None, None)
    assert world.min_separation[0] == world.min_separation[1] > 0.0


def test_each_robot_obeys_its_own_setpoint_and_a_finished_one_stays_a_body() -> None:
    s = parse_scenario(FAST.replace("goal = [10.0, 5.0]", "goal = [4.0, 6.0]"))
    world = FleetWorld(s)
    truth, _ = world.step([_go(0.0, 10.0), _go(0.0, -10.0)])
    assert world.outcomes[0] == "success"
    assert world.outcomes[1] is None
    assert truth.ugvs[1].y == pytest.approx(4.0)
    parked = truth.ugvs[0]
    truth, _ = world.step([_go(0.0, 10.0), None])  # a finished robot ignores its setpoint
    assert (truth.ugvs[0].x, truth.ugvs[0].y) == (parked.x, parked.y)
    assert len(world.bodies()) == 2  # still there for the others


def test_drones_sense_every_robot_as_an_unlabelled_obstacle() -> None:
    s = parse_scenario(FAST.replace("count = 0", "count = 3")
                       .replace("max_speed = 20.0", "max_speed = 2.0"))
    world = FleetWorld(s)
    bodies = world.bodies()
    assert [b.id for b in bodies] == [0, 1, 2, 3, 4]
    assert [(b.x, b.y) for b in bodies[3:]] == [(4.0, 5.0), (6.0, 5.0)]
    assert bodies[3].radius == s.ugv.radius
    observer = make_observer(world.drones[0])
    truth = world.truth
    tracks = observer.update(bodies, truth.uavs[0], truth.tick, truth.t)
    seen = {(round(k.x, 6), round(k.y, 6)) for k in tracks.tracks}
    assert {(4.0, 5.0), (6.0, 5.0)} <= seen  # ideal perception: the robots are tracks


def test_a_one_vehicle_scenario_is_one_body_of_the_fleet_world() -> None:
    world = FleetWorld(Scenario())
    assert len(world.truth.ugvs) == 1
    assert len(world.truth.uavs) == 1
