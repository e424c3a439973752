"""The most critical obstacle (Sec. II-A 1, four steps)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from ugv_planner.critical import (
    in_critical_area,
    is_approaching,
    is_approaching_path,
    is_static,
    make_path,
    most_critical_obstacle,
    obstacle_velocity,
    path_distance_rate,
    safe_zone_radius,
)
from ugv_planner.memory import Observation
from ugv_planner.paper_params import PaperParams

PATH = make_path((0.0, 0.0), (10.0, 0.0), 2.0)


def _history(points: list[tuple[float, float]], robots: list[tuple[float, float]] | None = None,
             velocity: tuple[float, float] = (0.0, 0.0)) -> tuple[Observation, ...]:
    robots = robots or [(0.0, 0.0)] * len(points)
    out = []
    for k, ((x, y), (rx, ry)) in enumerate(zip(points, robots, strict=True)):
        out.append(Observation(0.1 * k, math.hypot(x - rx, y - ry), math.atan2(y - ry, x - rx),
                               x, y, velocity[0], velocity[1], 0.25))
    return tuple(out)


def test_critical_area_and_safe_zone() -> None:
    assert in_critical_area(2.75, 3.0, 0.25)
    assert not in_critical_area(2.7501, 3.0, 0.25)
    assert safe_zone_radius(0.25, 0.25) == 0.5


def test_velocity_state_or_measured() -> None:
    history = _history([(3.0, 0.0), (3.1, 0.0)], velocity=(9.0, 9.0))
    assert obstacle_velocity(history, "state") == (9.0, 9.0)
    assert obstacle_velocity(history, "measured") == pytest.approx((1.0, 0.0))


def test_intended_and_literal_approach_differ_after_a_dodge() -> None:
    # static obstacle ahead; the robot has just side-stepped, so r grew on the last frame
    history = _history([(3.0, 0.0)] * 4, robots=[(0.0, 0.0), (0.1, 0.0), (0.2, 0.0), (0.2, -1.5)])
    path = make_path((0.2, -1.5), (10.0, 0.0), 2.0)
    assert history[-1].r > history[-2].r
    assert not is_approaching(history, path, "literal", (0.0, 0.0))
    assert is_approaching(history, path, "intended", (0.0, 0.0))


def test_receding_obstacle_is_not_approaching() -> None:
    history = _history([(3.0 + 0.3 * k, 0.0) for k in range(4)], velocity=(3.0, 0.0))
    assert not is_approaching(history, PATH, "intended", (3.0, 0.0))
    assert not is_approaching(history, PATH, "literal", (3.0, 0.0))


def test_approaching_path_by_rate_or_inside_safe_zone() -> None:
    towards = _history([(3.0, 2.0 - 0.1 * k) for k in range(4)], velocity=(0.0, -1.0))
    assert path_distance_rate(towards[-1].position, (0.0, -1.0), PATH) == pytest.approx(-1.0)
    for approach in ("intended", "literal"):
        assert is_approaching_path(towards, PATH, approach, (0.0, -1.0), 0.5)
    along = _history([(3.0 - 0.1 * k, 1.0) for k in range(4)], velocity=(-1.0, 0.0))
    assert not is_approaching_path(along, PATH, "intended", (-1.0, 0.0), 0.5)
    on_path = _history([(3.0, 0.3 + 0.01 * k) for k in range(4)], velocity=(0.0, 0.1))
    assert is_approaching_path(on_path, PATH, "intended", (0.0, 0.1), 0.5)


def test_static_threshold() -> None:
    slow = _history([(3.0 + 0.001 * k, 0.0) for k in range(4)], velocity=(0.01, 0.0))
    fast = _history([(3.0 + 0.1 * k, 0.0) for k in range(4)], velocity=(1.0, 0.0))
    for mode in ("state", "measured"):
        assert is_static(slow, mode, 0.05)
        assert not is_static(fast, mode, 0.05)


def test_most_critical_is_nearest_qualifying_obstacle() -> None:
    config = PaperParams()
    near_receding = _history([(1.0 + 0.2 * k, 0.1) for k in range(4)], velocity=(2.0, 0.0))
    near = _history([(2.0, 0.1)] * 4)
    far = _history([(2.5, -0.1)] * 4)
    short = _history([(1.5, 0.0)] * 3)  # only three observations stored
    memory = {1: far, 2: near, 3: near_receding, 4: short}
    found = most_critical_obstacle(memory, PATH, config)
    assert found is not None
    assert found[0] == 2
    assert found[1] is near
    assert most_critical_obstacle({}, PATH, config) is None


def test_most_critical_tie_goes_to_smaller_id() -> None:
    config = dataclasses.replace(PaperParams(), approach="literal")
    a = _history([(2.0, 0.1)] * 4, robots=[(-0.3 + 0.1 * k, 0.0) for k in range(4)])
    b = _history([(2.0, -0.1)] * 4, robots=[(-0.3 + 0.1 * k, 0.0) for k in range(4)])
    for memory in ({8: a, 5: b}, {5: b, 8: a}):
        found = most_critical_obstacle(memory, PATH, config)
        assert found is not None
        assert found[0] == 5
