"""Geometry helpers (Fig. 2, Fig. 4): properties with hypothesis, degenerate cases by hand."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from ugv_planner.geometry import (
    closest_point_on_segment,
    cubic_eval,
    cubic_extrapolate,
    cubic_through,
    first_root,
    intermediate_targets,
    point_segment_distance,
    safe_zone_escape,
    segment_parameter,
    tangent_points,
    tangent_ray,
)

coord = st.floats(-20.0, 20.0, allow_nan=False)
point = st.tuples(coord, coord)
radius = st.floats(0.1, 3.0)
angle = st.floats(-math.pi, math.pi)


@given(centre=point, r=radius, k=st.floats(1.01, 10.0), a=angle)
def test_tangent_points_lie_on_circle_and_are_perpendicular(
        centre: tuple[float, float], r: float, k: float, a: float) -> None:
    outside = (centre[0] + k * r * math.cos(a), centre[1] + k * r * math.sin(a))
    tangents = tangent_points(outside, centre, r)
    assert tangents is not None
    ccw, cw = tangents
    for touch in (ccw, cw):
        assert math.dist(touch, centre) == pytest.approx(r, rel=1e-9)
        radial = (touch[0] - centre[0], touch[1] - centre[1])
        line = (touch[0] - outside[0], touch[1] - outside[1])
        norms = math.hypot(*radial) * math.hypot(*line)
        cos = (radial[0] * line[0] + radial[1] * line[1]) / norms
        assert cos == pytest.approx(0.0, abs=1e-7)
    to_centre = (centre[0] - outside[0], centre[1] - outside[1])
    assert to_centre[0] * (ccw[1] - outside[1]) - to_centre[1] * (ccw[0] - outside[0]) > 0.0
    assert to_centre[0] * (cw[1] - outside[1]) - to_centre[1] * (cw[0] - outside[0]) < 0.0


def test_no_tangent_from_inside_or_on_circle() -> None:
    assert tangent_points((0.5, 0.0), (0.0, 0.0), 1.0) is None
    assert tangent_points((1.0, 0.0), (0.0, 0.0), 1.0) is None


@given(robot=point, target=point, centre=point, r=radius)
def test_intermediate_targets_lie_outside_the_safe_zone(
        robot: tuple[float, float], target: tuple[float, float], centre: tuple[float, float],
        r: float) -> None:
    for detour in intermediate_targets(robot, target, centre, r):
        assert all(math.isfinite(v) for v in detour)
        assert math.dist(detour, centre) >= r * (1.0 - 1e-9)


@given(robot=point, target=point, centre=point, r=radius)
def test_intermediate_target_paths_keep_circle_on_their_sides(
        robot: tuple[float, float], target: tuple[float, float], centre: tuple[float, float],
        r: float) -> None:
    # the left detour passes the circle on the robot's left, for a circle between the two
    assume(min(math.dist(robot, centre), math.dist(target, centre)) > 1.5 * r)
    assume(0.05 < segment_parameter(centre, robot, target) < 0.95)
    left, right = intermediate_targets(robot, target, centre, r)
    for detour, sign in ((left, 1.0), (right, -1.0)):
        d = (detour[0] - robot[0], detour[1] - robot[1])
        c = (centre[0] - robot[0], centre[1] - robot[1])
        # centre is on the right of robot->left detour (cross < 0), left of robot->right
        assert sign * (d[0] * c[1] - d[1] * c[0]) <= 1e-9 * (1.0 + math.hypot(*d) * math.hypot(*c))


def test_intermediate_targets_symmetric_fig_4() -> None:
    left, right = intermediate_targets((0.0, 0.0), (10.0, 0.0), (5.0, 0.0), 1.0)
    height = 5.0 * math.tan(math.asin(1.0 / 5.0))
    assert left == pytest.approx((5.0, height))
    assert right == pytest.approx((5.0, -height))


def test_intermediate_targets_with_robot_inside_safe_zone() -> None:
    # robot inside: it is moved radially onto the circle and uses the tangent there
    left, right = intermediate_targets((4.5, 0.0), (10.0, 0.0), (5.0, 0.0), 1.0)
    assert left[0] == pytest.approx(4.0)
    assert left[1] > 0.0 > right[1]
    assert right == pytest.approx((left[0], -left[1]))


def test_intermediate_targets_parallel_tangents_fall_back_to_the_tangent() -> None:
    # robot and target on opposite sides of the circle: the tangents are parallel, and the
    # shortest path around starts along the circle's tangent at the robot
    left, right = intermediate_targets((-1.0, 0.0), (1.0, 0.0), (0.0, 0.0), 1.0)
    assert left == pytest.approx((-1.0, 1.0))
    assert right == pytest.approx((-1.0, -1.0))


def _heading(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


@given(robot=point, target=point, centre=point, r=radius)
def test_detour_heading_is_the_first_leg_of_the_shortest_path(
        robot: tuple[float, float], target: tuple[float, float], centre: tuple[float, float],
        r: float) -> None:
    # the shortest path passing the circle on one side leaves the robot along its tangent
    # on that side, whether the tangents meet in front (Fig. 4) or not (the fallback)
    assume(math.dist(robot, centre) > 1.01 * r)
    assume(math.dist(robot, target) > 1e-3)
    tangents = tangent_points(robot, centre, r)
    assert tangents is not None
    for detour, touch in zip(intermediate_targets(robot, target, centre, r), tangents,
                             strict=True):
        turn = math.remainder(_heading(robot, detour) - _heading(robot, touch), math.tau)
        assert turn == pytest.approx(0.0, abs=1e-6)
        # and the straight leg to it never enters the circle
        assert point_segment_distance(centre, robot, detour) >= r * (1.0 - 1e-6)


def test_tangents_meeting_behind_fall_back_to_the_robot_tangent_point() -> None:
    # robot and target both close beside the circle, a quarter turn apart: the left
    # detour's two tangents meet behind the robot and behind the target
    robot, target, centre = (1.5, 0.0), (0.0, 1.05), (0.0, 0.0)
    left, _ = intermediate_targets(robot, target, centre, 1.0)
    tangents = tangent_points(robot, centre, 1.0)
    assert tangents is not None
    assert left == pytest.approx(tangents[0])
    assert math.dist(left, centre) == pytest.approx(1.0)


def test_tangent_ray_from_inside_is_perpendicular_to_radius() -> None:
    origin, direction = tangent_ray((0.5, 0.0), (0.0, 0.0), 1.0, 1)
    assert origin == pytest.approx((1.0, 0.0))
    assert direction[0] == pytest.approx(0.0)
    assert direction[1] < 0.0  # circle on the right


@given(p=point, a=point, b=point)
def test_point_segment_distance_matches_brute_force(
        p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> None:
    n = 2001
    samples = min(math.dist(p, (a[0] + (b[0] - a[0]) * i / (n - 1),
                                a[1] + (b[1] - a[1]) * i / (n - 1))) for i in range(n))
    exact = point_segment_distance(p, a, b)
    assert exact <= samples + 1e-9
    assert samples - exact <= math.dist(a, b) / (n - 1) + 1e-9
    assert math.dist(p, closest_point_on_segment(p, a, b)) == pytest.approx(exact)


coefficient = st.floats(-5.0, 5.0)


@given(c=st.tuples(coefficient, coefficient, coefficient, coefficient),
       t0=st.floats(0.0, 100.0), gaps=st.tuples(*[st.floats(0.05, 0.3)] * 3),
       ahead=st.floats(0.0, 1.0))
def test_cubic_extrapolation_is_exact_on_cubic_data(
        c: tuple[float, float, float, float], t0: float, gaps: tuple[float, float, float],
        ahead: float) -> None:
    times = [t0, t0 + gaps[0], t0 + gaps[0] + gaps[1], t0 + sum(gaps)]

    def f(t: float) -> float:
        s = t - t0
        return c[0] + c[1] * s + c[2] * s * s + c[3] * s ** 3

    t = times[-1] + ahead
    value = cubic_extrapolate(times, [f(ti) for ti in times], t)
    assert value == pytest.approx(f(t), abs=1e-6 * (1.0 + sum(map(abs, c))) * (1.0 + t - t0) ** 3)


def test_cubic_through_repeated_time_fails() -> None:
    assert cubic_through([0.0, 0.1, 0.1, 0.3], [1.0, 2.0, 3.0, 4.0], 0.3) is None
    with pytest.raises(ValueError, match="four"):
        cubic_through([0.0, 0.1], [1.0, 2.0], 0.1)


@given(roots=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3), scale=st.floats(0.5, 2.0))
def test_first_root_finds_smallest_root_in_window(roots: list[float], scale: float) -> None:
    # p(s) = -scale (s - a)(s - b)(s - c): positive before the smallest root, which is
    # simple (a double root only grazes zero and may round to either side)
    a, b, c = sorted(roots)
    assume(b - a > 1e-3)
    coeffs = (scale * a * b * c, -scale * (a * b + b * c + a * c), scale * (a + b + c), -scale)
    lo = a - 1.0
    found = first_root(coeffs, lo, 10.0)
    assert found is not None
    assert found == pytest.approx(a, abs=1e-5)
    assert cubic_eval(coeffs, found) <= 1e-9


def test_first_root_none_without_root_and_lo_when_already_below() -> None:
    assert first_root((1.0, 0.0, 1.0, 0.0), 0.0, 5.0) is None  # 1 + s² > 0
    assert first_root((-1.0, 1.0, 0.0, 0.0), 0.0, 5.0) == 0.0
    assert first_root((1.0, -1.0, 0.0, 0.0), 2.0, 5.0) == 2.0  # already below at lo
    assert first_root((1.0, -1.0, 0.0, 0.0), 0.0, 0.5) is None
    assert first_root((1.0, -1.0, 0.0, 0.0), 0.0, 5.0) == pytest.approx(1.0, abs=1e-6)


speed_below_v = st.floats(0.0, 1.99)


@given(offset=angle, depth=st.floats(0.0, 0.999), target=point, heading=angle,
       obstacle_speed=speed_below_v)
def test_escape_from_inside_the_safe_zone_increases_the_distance(
        offset: float, depth: float, target: tuple[float, float], heading: float,
        obstacle_speed: float) -> None:
    # the robot anywhere inside r_osz = 0.5, the obstacle moving in any direction slower
    # than V = 2: one frame of the escape (kinematic robot) leaves it farther away
    centre, r_osz, speed, dt = (1.0, -2.0), 0.5, 2.0, 0.1
    robot = (centre[0] + depth * r_osz * math.cos(offset),
             centre[1] + depth * r_osz * math.sin(offset))
    velocity = (obstacle_speed * math.cos(heading), obstacle_speed * math.sin(heading))
    d = safe_zone_escape(robot, centre, velocity, target, speed)
    assert math.hypot(*d) == pytest.approx(1.0)
    robot_next = (robot[0] + speed * d[0] * dt, robot[1] + speed * d[1] * dt)
    centre_next = (centre[0] + velocity[0] * dt, centre[1] + velocity[1] * dt)
    assert math.dist(robot_next, centre_next) > math.dist(robot, centre)


def test_escape_leans_to_the_target_side_and_heads_straight_when_free() -> None:
    centre, robot = (0.0, 0.0), (0.2, 0.0)
    # a static obstacle, the target straight up: the escape leaves outwards and upwards
    d = safe_zone_escape(robot, centre, (0.0, 0.0), (0.2, 10.0), 2.0)
    assert d[0] > 0.0
    assert d[1] > 0.0
    # a target straight out: head for it
    assert safe_zone_escape(robot, centre, (0.0, 0.0), (5.0, 0.0), 2.0) == (1.0, 0.0)
    # the obstacle chasing at nearly V: straight out
    d = safe_zone_escape(robot, centre, (1.9, 0.0), (0.2, 10.0), 2.0)
    assert d == pytest.approx((1.0, 0.0))
