"""The six cases of Sec. II-A 2 with hand-built track lists (one test per case)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import pytest

from protocol.messages import PlanState, VelocityCommand
from ugv_planner import PaperPlanner
from ugv_planner.cases import (
    Case,
    came_from_side,
    case_2_heading,
    classify,
    collision_estimate,
    in_region_ii,
)
from ugv_planner.critical import make_path
from ugv_planner.geometry import intermediate_targets
from ugv_planner.memory import Observation
from ugv_planner.paper_params import PaperParams

TARGET = (10.0, -0.5)  # the conftest's default waypoint: region II is x >= 0, y <= 0
DT = 0.1
Feed = Callable[..., tuple[VelocityCommand, PlanState]]
MoverFactory = Callable[..., Any]
MODES = [(a, s) for a in ("intended", "literal") for s in ("state", "measured")]
D_SZ = 0.25
"""The frames below are built for r_osz = 0.5 m (d_sz = r_robot, not the default)."""
R_OSZ = 0.25 + D_SZ


def _planner(approach: str = "intended", track_input: str = "state",
             target: tuple[float, float] = TARGET) -> PaperPlanner:
    config = dataclasses.replace(PaperParams(), approach=approach, track_input=track_input,
                                 safe_zone_distance=D_SZ)
    return PaperPlanner(config, [target], 0.2)


def _side(point: tuple[float, ...], target: tuple[float, float] = TARGET) -> float:
    """Signed distance of ``point`` from the line origin -> target (> 0: left)."""
    return (target[0] * point[1] - target[1] * point[0]) / math.hypot(*target)


def _via(point: tuple[float, ...], target: tuple[float, float] = TARGET) -> float:
    return math.hypot(point[0], point[1]) + math.dist(point, target)


def _unit(v: tuple[float, float]) -> tuple[float, float]:
    n = math.hypot(*v)
    return (v[0] / n, v[1] / n)


def test_case_1_no_obstacle_heads_at_target(feed: Feed) -> None:
    command, state = feed(_planner(), [])
    assert state.case == 1
    assert state.most_critical_obstacle == -1
    assert state.intermediate_target == ()
    ux, uy = _unit(TARGET)
    assert command.vx == pytest.approx(2.0 * ux)
    assert command.vy == pytest.approx(2.0 * uy)


@pytest.mark.parametrize(("approach", "track_input"), MODES)
def test_case_3_static_on_path_takes_shorter_side(feed: Feed, mover: MoverFactory, approach: str,
                                                  track_input: str) -> None:
    obstacle = (2.0, 0.05)  # 0.15 m left of the path: the right detour is shorter
    command, state = feed(_planner(approach, track_input), [mover(3, obstacle)])
    assert state.case == 3
    assert state.most_critical_obstacle == 3
    point = state.intermediate_target
    assert math.dist(point, obstacle) >= R_OSZ - 1e-9
    assert _side(point) < 0.0
    left, right = intermediate_targets((0.0, 0.0), TARGET, obstacle, R_OSZ)
    assert _via(point) < _via(left)
    assert point == pytest.approx(right)
    assert _unit((command.vx, command.vy)) == pytest.approx(_unit((point[0], point[1])))


@pytest.mark.parametrize(("approach", "track_input"), MODES)
@pytest.mark.parametrize(("target", "final", "velocity", "expected_side"), [
    (TARGET, (2.0, 0.05), (0.0, -1.0), 1.0),        # comes from the left
    ((10.0, 0.5), (2.0, -0.05), (0.0, 1.0), -1.0),  # mirrored: comes from the right
])
def test_case_4_moving_on_path_passes_on_the_side_it_came_from(
        feed: Feed, mover: MoverFactory, approach: str, track_input: str,
        target: tuple[float, float], final: tuple[float, float], velocity: tuple[float, float],
        expected_side: float) -> None:
    planner = _planner(approach, track_input, target)
    _, state = feed(planner, [mover(4, final, velocity)], target=target)
    assert state.case == 4
    point = state.intermediate_target
    assert math.dist(point, final) >= R_OSZ - 1e-9
    assert _side(point, target) * expected_side > 0.0
    # here the side it came from is the longer way round
    left, right = intermediate_targets((0.0, 0.0), target, final, R_OSZ)
    other = right if point == pytest.approx(left) else left
    assert _via(point, target) > _via(other, target)


@pytest.mark.parametrize(("approach", "track_input"), MODES)
def test_case_6_crossing_from_left_first_detours_behind(
        feed: Feed, mover: MoverFactory, approach: str, track_input: str) -> None:
    obstacle = (1.5, 1.1)  # 1.2 m left of the path, crossing at 2 m/s: touches in ~0.35 s
    _, state = feed(_planner(approach, track_input), [mover(6, obstacle, (0.0, -2.0))])
    assert state.case == 6
    point = state.intermediate_target
    assert math.dist(point, obstacle) >= R_OSZ - 1e-9
    assert _side(point) > _side(obstacle)  # behind it: beyond the obstacle, not between
    left, right = intermediate_targets((0.0, 0.0), TARGET, obstacle, R_OSZ)
    assert _via(point) == pytest.approx(max(_via(left), _via(right)))


@pytest.mark.parametrize(("approach", "track_input"), MODES)
def test_case_5_slow_crossing_arrives_after_robot(feed: Feed, mover: MoverFactory, approach: str,
                                                  track_input: str) -> None:
    # 1.3 m from the path at 0.4 m/s: touches in ~2 s; the robot passes x = 1.6 in 0.8 s
    command, state = feed(_planner(approach, track_input), [mover(5, (1.6, 1.2), (0.0, -0.4))])
    assert state.case == 5
    assert state.most_critical_obstacle == 5
    assert state.intermediate_target == ()
    ux, uy = _unit(TARGET)
    assert (command.vx, command.vy) == pytest.approx((2.0 * ux, 2.0 * uy))


def test_case_5_when_no_touch_within_horizon(feed: Feed, mover: MoverFactory) -> None:
    # 0.1 m/s towards the path: the touch is beyond path length / V, so no root is found
    _, state = feed(_planner(), [mover(5, (1.6, 1.2), (0.0, -0.1))])
    assert state.case == 5


@pytest.mark.parametrize(("approach", "track_input"), MODES)
def test_case_2_region_ii_turns_perpendicular(feed: Feed, mover: MoverFactory, approach: str,
                                              track_input: str) -> None:
    obstacle = (1.6, -1.0)  # region II: the quadrant x >= 0, y <= 0 holding the target
    command, state = feed(_planner(approach, track_input), [mover(2, obstacle, (0.0, 1.0))])
    assert state.case == 2
    assert state.intermediate_target == ()
    away = (-obstacle[0], -obstacle[1])  # obstacle -> robot
    assert command.vx * away[0] + command.vy * away[1] == pytest.approx(0.0, abs=1e-9)
    assert math.hypot(command.vx, command.vy) == pytest.approx(2.0)
    ux, uy = _unit(TARGET)
    assert command.vx * ux + command.vy * uy > 0.0  # the perpendicular nearer the target


def test_region_ii_is_the_target_quadrant() -> None:
    robot, target = (1.0, 1.0), (4.0, 5.0)
    assert in_region_ii((2.0, 3.0), robot, target)
    assert in_region_ii((1.0, 9.0), robot, target)  # on the axis: closed quadrant
    for point in ((0.0, 3.0), (2.0, 0.0), (0.0, 0.0)):
        assert not in_region_ii(point, robot, target)
    # a target on an axis: region II is the half-plane towards it
    assert in_region_ii((5.0, -3.0), robot, (6.0, 1.0))
    assert not in_region_ii((0.0, 3.0), robot, (6.0, 1.0))


def test_case_2_heading_picks_perpendicular_towards_target() -> None:
    heading = case_2_heading((1.0, 1.0), (0.0, 0.0), (1.0, 0.0))
    assert heading == pytest.approx((math.sqrt(0.5), -math.sqrt(0.5)))
    heading = case_2_heading((1.0, -1.0), (0.0, 0.0), (1.0, 0.0))
    assert heading == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))


def _history(points: list[tuple[float, float]], robot: tuple[float, float] = (0.0, 0.0),
             velocity: tuple[float, float] = (0.0, 0.0)) -> tuple[Observation, ...]:
    out = []
    for k, (x, y) in enumerate(points):
        dx, dy = x - robot[0], y - robot[1]
        out.append(Observation(k * 0.1, math.hypot(dx, dy), math.atan2(dy, dx), x, y,
                               velocity[0], velocity[1], 0.25))
    return tuple(out)


def test_came_from_side_follows_phi() -> None:
    path = make_path((0.0, 0.0), (10.0, 0.0), 2.0)
    rising = _history([(3.0, -0.3), (3.0, -0.2), (3.0, -0.1), (3.0, 0.0)], velocity=(0.0, 1.0))
    assert came_from_side(rising, path, "literal", (0.0, 1.0)) == -1
    assert came_from_side(rising, path, "intended", (0.0, 1.0)) == -1
    head_on = _history([(3.0, 0.0)] * 4)
    assert came_from_side(head_on, path, "literal", (-1.0, 0.0)) == 0
    assert came_from_side(head_on, path, "intended", (-1.0, 0.0)) == 0


def test_collision_estimate_linear_crossing() -> None:
    # centre at y = 1.5 - t (t = 0.3 now), r_osz 0.5: touches when y = 0.5, at t = 1.0
    path = make_path((0.0, 0.0), (10.0, 0.0), 2.0)
    history = _history([(3.0, 1.5 - k * 0.1) for k in range(4)], velocity=(0.0, -1.0))
    estimate = collision_estimate(history, path, 0.5, 0.3)
    assert estimate is not None
    assert estimate.obstacle_time == pytest.approx(0.7, abs=1e-5)
    assert estimate.collision_point == pytest.approx((3.0, 0.0), abs=1e-5)
    assert estimate.robot_time == pytest.approx(1.5, abs=1e-5)
    receding = _history([(3.0, 1.2 + k * 0.1) for k in range(4)])
    assert collision_estimate(receding, path, 0.5, 0.3) is None


def test_classify_static_versus_moving_on_path() -> None:
    path = make_path((0.0, 0.0), (10.0, -1.0), 2.0)
    config = PaperParams()
    static = _history([(3.0, 0.05)] * 4)
    assert classify(static, path, config, 0.3) is Case.CASE_3
    moving = _history([(3.0, 0.35 - 0.1 * k) for k in range(4)], velocity=(0.0, -1.0))
    assert not in_region_ii(moving[-1].position, path.robot, path.target)
    assert classify(moving, path, config, 0.3) is Case.CASE_4


def test_case_2_away_turns_against_the_obstacles_crossing_motion() -> None:
    from ugv_planner.cases import case_2_away_heading
    obstacle, robot = (1.0, 1.0), (0.0, 0.0)
    target_side = case_2_heading(obstacle, robot, (1.0, 0.0))
    assert target_side == pytest.approx((math.sqrt(0.5), -math.sqrt(0.5)))
    # crossing the line of sight towards (+x, -y), the target side: escape the other way
    escape = case_2_away_heading(obstacle, robot, (1.0, -1.0), target_side)
    assert escape == pytest.approx((-math.sqrt(0.5), math.sqrt(0.5)))
    # crossing towards (-x, +y): the escape is the target side
    assert case_2_away_heading(obstacle, robot, (-1.0, 1.0), target_side) == pytest.approx(
        target_side)
    # head-on, no motion across the line of sight: keep the paper's target side
    assert case_2_away_heading(obstacle, robot, (-1.0, -1.0), target_side) == target_side


@pytest.mark.parametrize("velocity", [(0.0, 0.0), (-1.5, 0.0), (0.0, -1.5), (1.0, -1.5)])
def test_robot_inside_the_safe_zone_escapes_outwards(feed: Feed, mover: MoverFactory,
                                                     velocity: tuple[float, float]) -> None:
    # the robot ends 0.32 m from the obstacle's centre (r_osz = 0.5): no tangent exists, so
    # it takes the escape, whose outward speed beats the obstacle's closing speed
    obstacle = mover(4, (0.1, 0.3), velocity)
    command, state = feed(_planner(), [obstacle])
    assert state.most_critical_obstacle == 4
    assert state.case in (3, 4)
    assert state.intermediate_target == ()
    out = _unit((-0.1, -0.3))
    closing = velocity[0] * out[0] + velocity[1] * out[1]
    assert command.vx * out[0] + command.vy * out[1] > closing
    assert math.hypot(command.vx, command.vy) == pytest.approx(2.0)
