"""The velocity-space planners (vo, orca, sampling) on hand-made tracks: they keep
straight when nothing is near, leave a head-on collision course, stop at the goal, and
the sampling planner uses the covariance and the border mirroring it claims to."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compose.run.inprocess import run_episode
from protocol.messages import Track, TrackList, VehicleState
from protocol.scenario import Scenario, with_overrides
from ugv_planner.registry import make_planner
from ugv_planner.sampling import Rollouts, _mirror
from ugv_planner.sampling_kernel import disc_depth as _depth
from ugv_planner.velocity_space import Obstacles, time_to_collision

GOAL = (10.0, 0.0)
SCENARIO = Scenario(waypoints=(GOAL,))
ZERO_COV = (0.0,) * 16


def _track(x: float, y: float, vx: float = 0.0, vy: float = 0.0, ident: int = 1,
           cov: tuple[float, ...] = ZERO_COV) -> Track:
    return Track(id=ident, x=x, y=y, vx=vx, vy=vy, covariance=cov, radius=0.25)


def _plan(name: str, tracks: tuple[Track, ...], at: tuple[float, float] = (0.0, 0.0),
          **params: float) -> tuple[float, float, int]:
    scenario = with_overrides(SCENARIO, {"planner.name": name, **{
        f"planner.params.{k}": v for k, v in params.items()}})
    planner = make_planner(scenario)
    command, plan = planner.plan(TrackList(0, 0.0, 0, tracks), VehicleState(*at), 0, 0.0)
    return command.vx, command.vy, plan.most_critical_obstacle


def test_time_to_collision_head_on() -> None:
    obstacles = Obstacles(np.array([[5.0, 0.0]]), np.array([[-1.0, 0.0]]), np.array([0.25]),
                          np.zeros(1), np.zeros(1), np.array([3]))
    tau = time_to_collision(np.zeros(2), np.array([[1.0, 0.0], [0.0, 1.0]]), obstacles,
                            np.array([0.5]))
    assert tau[0, 0] == pytest.approx((5.0 - 0.5) / 2.0)  # closing at 2 m/s
    assert math.isinf(tau[1, 0])  # sideways at 1 m/s: the gap never closes to 0.5 m


@pytest.mark.parametrize("name", ["vo", "orca", "sampling"])
def test_straight_at_the_waypoint_when_nothing_is_near(name: str) -> None:
    vx, vy, _ = _plan(name, ())
    assert (vx, vy) == pytest.approx((2.0, 0.0), abs=1e-6)


@pytest.mark.parametrize("name", ["vo", "orca", "sampling"])
def test_leaves_a_head_on_collision_course(name: str) -> None:
    vx, vy, _ = _plan(name, (_track(2.0, 0.0, vx=-1.5),))
    # straight on, the bodies meet in under 0.5 s; the setpoint must turn away from it
    assert abs(math.atan2(vy, vx)) > math.radians(20)


@pytest.mark.parametrize("name", ["vo", "orca", "sampling"])
def test_stops_at_the_goal(name: str) -> None:
    assert _plan(name, (), at=GOAL)[:2] == (0.0, 0.0)


def test_sampling_keeps_more_room_from_an_uncertain_track() -> None:
    sure = _plan("sampling", (_track(3.0, 0.3),), z=2.0)
    loose_cov = tuple(0.09 if i in (0, 5) else 0.0 for i in range(16))  # σ = 0.3 m per axis
    loose = _plan("sampling", (_track(3.0, 0.3, cov=loose_cov),), z=2.0)
    # holding the setpoint, the robot passes the track further off when it is less certain
    assert _closest(loose[:2], (3.0, 0.3)) > _closest(sure[:2], (3.0, 0.3)) + 0.05


def _closest(velocity: tuple[float, float], point: tuple[float, float]) -> float:
    speed2 = velocity[0] ** 2 + velocity[1] ** 2
    s = max(0.0, (point[0] * velocity[0] + point[1] * velocity[1]) / speed2)
    return math.hypot(point[0] - s * velocity[0], point[1] - s * velocity[1])


def test_mirror_folds_positions_like_the_world() -> None:
    free = np.array([[10.5, 5.0], [-0.5, 11.0]])
    out = _mirror(free, np.array([[0.25], [0.25]]), np.array([10.0, 10.0]))
    # centres live in [0.25, 9.75]: 0.75 past a border comes back 0.75 inside it
    assert out == pytest.approx(np.array([[9.0, 5.0], [1.0, 8.5]]))


def test_sampling_beats_the_paper_on_fixed_seeds() -> None:
    base = with_overrides(Scenario(), {"obstacles.count": 10})
    wins = {name: sum(run_episode(with_overrides(base, {"planner.name": name, "seed": s}))
                      .outcome == "success" for s in range(20)) for name in ("paper", "sampling")}
    assert wins["sampling"] == 20
    assert wins["paper"] <= 16


def test_sampling_rover_rollout_obeys_the_turn_limit() -> None:
    rover = with_overrides(SCENARIO, {"planner.name": "sampling", "ugv.model": "rover"})
    planner = make_planner(rover)
    points, _ = planner._rollout(np.array([1.0 + 5.0j]), np.array([2.0 + 0.0j]),
                                 np.array([-2.0 + 0.0j]), 3)
    # asked to reverse at 2 m/s: after 0.1 s it has turned at most 90°/s x 0.1 s
    step = points[0, 0] - (1.0 + 5.0j)
    assert abs(math.atan2(step.imag, step.real)) <= math.radians(9.0) + 1e-9
    assert step.real > 0.1  # still moving forwards



def test_sampling_rover_rollout_sets_off_anywhere_from_rest() -> None:
    rover = with_overrides(SCENARIO, {"planner.name": "sampling", "ugv.model": "rover"})
    planner = make_planner(rover)
    # a velocity left by rounding (1e-17 m/s up) is rest, as world_sim has it: no turn limit
    points, _ = planner._rollout(np.array([5.0 + 5.0j, 5.0 + 5.0j]),
                                 np.array([1e-17j, 0.0j]), np.array([-2.0, -2.0 + 0.0j]), 2)
    assert points[0] == pytest.approx(points[1])
    assert points[0, 1].real == pytest.approx(4.96)  # 0.01 + 0.03 m at 2 m/s² to -x
    assert abs(points[0, 1].imag - 5.0) < 1e-9


@pytest.mark.parametrize("model", ["kinematic", "rover"])
def test_sampling_branches_hold_each_setpoint_then_try_every_way_on(model: str) -> None:
    scenario = with_overrides(Scenario(waypoints=((9.0, 8.0),)), {
        "planner.name": "sampling", "ugv.model": model, "planner.params.branches": 4,
        "planner.params.rover.branches": 4})
    planner = make_planner(scenario)
    robot, v0, goal = np.array([1.0, 5.0]), np.array([1.0, 0.0]), np.array([9.0, 8.0])
    candidates = np.array([[2.0, 0.0], [0.0, 2.0], [-1.0, 0.0]])
    roll = planner._paths(robot, v0, candidates, goal)
    paths, ways = roll.whole(), roll.ways
    paths = np.stack((paths.real, paths.imag), axis=-1)
    held = int(round(0.5 / 0.1))  # branch_time / step
    assert ways == 4 + 2  # four headings, standing still, straight at the waypoint
    assert paths.shape == (len(candidates) * ways, 15, 2)
    alone, _ = planner._rollout(np.full(3, 1.0 + 5.0j), np.full(3, 1.0 + 0.0j),
                                candidates[:, 0] + 1j * candidates[:, 1], held)
    for i in range(len(candidates)):
        rows = paths[i * ways:(i + 1) * ways]
        # every way on starts where the held setpoint led ...
        assert rows[:, :held, 0] == pytest.approx(np.broadcast_to(alone[i].real, (ways, held)))
        assert rows[:, :held, 1] == pytest.approx(np.broadcast_to(alone[i].imag, (ways, held)))
        # ... and they part after it (a reversal and a stop coincide for the rover)
        assert len({(round(x, 6), round(y, 6)) for x, y in rows[:, -1, :]}) >= ways - 2
    if model == "kinematic":
        # straight at the waypoint (the first way) from where the held setpoint led
        start = paths[ways, held - 1]
        direction = (goal - start) / np.linalg.norm(goal - start)
        assert paths[ways, held] - start == pytest.approx(direction * 2.0 * 0.1)
        assert paths[2 * ways - 1, -1] == pytest.approx(start)  # standing still stays


def test_sampling_without_branches_holds_each_setpoint_for_the_horizon() -> None:
    scenario = with_overrides(SCENARIO, {"planner.name": "sampling"})
    roll = make_planner(scenario)._paths(np.zeros(2), np.zeros(2), np.array([[1.0, 1.0]]),
                                         np.array(GOAL))
    assert roll.ways == 1
    assert roll.tail is None
    assert roll.whole()[0, -1] == pytest.approx(1.5 + 1.5j)


@pytest.mark.parametrize(("model", "key"), [("kinematic", "velocity_scale"),
                                            ("rover", "rover.velocity_scale")])
def test_sampling_predicts_a_noisy_track_on_at_its_velocity_scale(model: str, key: str) -> None:
    scenario = with_overrides(SCENARIO, {"planner.name": "sampling", "ugv.model": model,
                                         f"planner.params.{key}": 0.5})
    planner = make_planner(scenario)
    now = np.array([[3.0, 4.0], [6.0, 4.0]])
    v = np.array([[1.0, 0.5], [1.0, 0.5]])
    # the first track's velocity is uncertain (σ_v > 0), the second is ideal
    obstacles = Obstacles(now, v, np.full(2, 0.25), np.zeros(2), np.array([0.3, 0.0]),
                          np.array([1, 2]))
    centres = planner._predict(obstacles, np.zeros((2, 2)), 0.2)
    tau = planner._tau[:, None]
    # moved to now at the filtered velocity, then on at half of it; the ideal one at all
    assert centres[:, 0] == pytest.approx(now[0] + 0.5 * v[0] * tau)
    assert centres[:, 1] == pytest.approx(now[1] + v[1] * tau)
    plain = make_planner(with_overrides(scenario, {f"planner.params.{key}": 1.0}))
    assert plain._predict(obstacles, np.zeros((2, 2)), 0.2)[:, 0] == pytest.approx(
        now[0] + v[0] * tau)



def test_rover_scenarios_charge_a_noisy_track_where_its_velocity_may_take_it() -> None:
    scenario = with_overrides(SCENARIO, {"planner.name": "sampling", "ugv.model": "rover",
                                         "planner.params.rover.scenarios": 3.0})
    planner = make_planner(scenario)
    # a noisy track at rest (σ_v = 0.5 m/s); one rollout sits on it, one 1.5 m to its +x side
    obstacles = Obstacles(np.array([[5.0, 5.0]]), np.zeros((1, 2)), np.array([0.25]),
                          np.zeros(1), np.array([0.5]), np.array([1]))
    k = planner._tau.size
    head = np.array([[5.0 + 5.0j] * k, [6.5 + 5.0j] * k])
    centres = np.full((k, 1), 5.0 + 5.0j)
    seen = planner._tau[:, None]
    core = 0.5 + 0.35 + 0.5 * 0.3 * seen * seen
    depth = planner._scenario_depth(head, centres, core, obstacles, np.zeros((1, 2)), 0.0, 3.0)
    # the side rollout is clear of the nominal disc and reached only by the +x scenario,
    # which moves at 0.6 (rover.velocity_scale) of 3 σ_v / √2 from now: 1/5 of its depth
    plus_x = 5.0 + 0.6 * 3.0 * 0.5 / math.sqrt(2.0) * seen[:, 0]
    expected = np.maximum(core[:, 0] - np.abs(6.5 - plus_x), 0.0) / 5.0
    assert depth[1, :, 0] == pytest.approx(expected)
    assert expected[-1] > 0.0
    assert depth[0, :, 0] == pytest.approx(
        (core[:, 0] + sum(np.maximum(core[:, 0] - 0.6 * 3.0 * 0.5 / math.sqrt(2.0)
                                     * seen[:, 0], 0.0) for _ in range(4))) / 5.0)


def test_rover_scenarios_keep_each_track_with_its_own_predictions() -> None:
    planner = make_planner(with_overrides(SCENARIO, {"planner.name": "sampling",
                                                     "ugv.model": "rover"}))
    obstacles = Obstacles(np.array([[3.0, 4.0], [6.0, 5.0]]), np.array([[0.5, 0.0],
                                                                        [0.0, -0.8]]),
                          np.array([0.25, 0.4]), np.array([0.05, 0.1]), np.array([0.3, 0.6]),
                          np.array([1, 2]))
    accel, age, c = np.array([[0.1, 0.0], [0.0, 0.2]]), 0.3, planner._p.rover.scenarios
    k = planner._tau.size
    head = np.array([np.linspace(0, 5, k) + 4.0j, np.full(k, 6.5 + 5.0j)])
    core = np.array([[0.9, 1.2]]) + 0.1 * planner._tau[:, None]
    centres = planner._centres(obstacles, accel, age)
    expected = np.maximum(core[None] - np.abs(head[:, :, None] - centres[None]), 0.0)
    start = obstacles.p - obstacles.v * age
    for axis in (0, 1):
        for sign in (1.0, -1.0):  # one obstacle set per scenario, as written out by hand
            v = obstacles.v.copy()
            v[:, axis] += sign * c * obstacles.sigma_v / math.sqrt(2.0)
            other = planner._centres(Obstacles(start + v * age, v, obstacles.radius,
                                               obstacles.sigma_p, obstacles.sigma_v,
                                               obstacles.ids), accel, age)
            expected = expected + np.maximum(core[None] - np.abs(head[:, :, None]
                                                                 - other[None]), 0.0)
    depth = planner._scenario_depth(head, centres, core, obstacles, accel, age, c)
    assert c == 3.0  # the rover's default
    assert depth.shape == (2, k, 2)
    assert depth == pytest.approx(expected / 5.0)
    assert (depth[:, :, 0] != depth[:, :, 1]).any()


def test_rover_scenarios_leave_ideal_tracks_alone() -> None:
    tracks = TrackList(0, 0.0, 0, (_track(3.0, 0.3, -1.0, 0.0),))
    commands = []
    for c in (0.0, 3.0):
        scenario = with_overrides(SCENARIO, {"planner.name": "sampling", "ugv.model": "rover",
                                             "planner.params.rover.scenarios": c})
        commands.append(make_planner(scenario).plan(tracks, VehicleState(0.0, 0.0), 0, 0.0)[0])
    assert commands[0] == commands[1]


def test_depth_skips_only_discs_no_rollout_point_can_reach() -> None:
    rng = np.random.default_rng(4)
    points = rng.uniform(0, 3, (40, 15)) + 1j * rng.uniform(0, 3, (40, 15))
    # discs on the points' cloud, just past its reach, and far off
    centres = np.array([1.5 + 1.5j, 3.9 + 1.5j, 9.0 + 9.0j])[None].repeat(15, axis=0)
    radius = np.full((15, 3), 0.9)
    dense = np.maximum(radius[None] - np.abs(points[:, :, None] - centres[None]), 0.0)
    depth = _depth(points, centres, radius)
    assert np.array_equal(depth, dense)
    assert depth[:, :, 0].max() > 0.0
    assert not depth[:, :, 2].any()


def test_rover_discs_grow_by_what_an_obstacle_can_do_since_a_late_sensor_frame() -> None:
    rover = with_overrides(SCENARIO, {"planner.name": "sampling", "ugv.model": "rover"})
    planner, plain = (make_planner(rover),
                      make_planner(with_overrides(rover, {"planner.params.rover.stale": 0.0})))
    # a track at rest with no covariance; every rollout point just outside its largest disc
    obstacles = Obstacles(np.array([[5.0, 5.0]]), np.zeros((1, 2)), np.array([0.25]),
                          np.zeros(1), np.zeros(1), np.array([1]))
    p, k = planner._p, planner._tau.size
    seen = planner._tau + 0.3
    disc = 0.25 + 0.25 + p.rover.margin + 0.5 * p.accel * seen * seen
    gap = disc[-1] + 1e-3
    roll = Rollouts(np.full((1, k), 5.0 + gap + 5.0j), None, 1)
    robot, accel = np.array([0.0, 0.0]), np.zeros((1, 2))
    for age in (0.0, 0.3):
        assert plain._intrusion(robot, roll, obstacles, accel, age)[0][0] == 0.0
    assert planner._intrusion(robot, roll, obstacles, accel, 0.0)[0][0] == 0.0
    stale = 0.5 * SCENARIO.obstacles.max_acceleration * 0.3 ** 2
    expected = p.risk * np.sum(planner._weight * np.maximum(disc + stale - gap, 0.0))
    assert expected > 0.0
    assert planner._intrusion(robot, roll, obstacles, accel, 0.3)[0][0] == pytest.approx(expected)
