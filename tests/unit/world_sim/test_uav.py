"""The helper drone's body: hover at altitude, or follow the UGV within its speed limit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from protocol.scenario import MapConfig, UavConfig
from world_sim import initial_uav, uav_step
from world_sim.uav import survey_point, survey_route


def _distance_to_route(route: tuple[tuple[float, float], ...], p: np.ndarray) -> float:
    best = math.inf
    for a, b in zip(route, route[1:], strict=False):
        a_, d = np.asarray(a), np.subtract(b, a)
        f = 0.0 if not d.any() else float(np.clip(np.dot(p - a_, d) / np.dot(d, d), 0, 1))
        best = min(best, float(np.linalg.norm(p - (a_ + f * d))))
    return best


def test_hover_holds_the_point_at_altitude() -> None:
    cfg = UavConfig(mode="hover", hover_point=(5.0, 4.0), altitude=12.0)
    uav = initial_uav(cfg, (0.0, 0.0))
    for _ in range(5):
        uav = uav_step(uav, (1.0, 2.0), cfg, 0.1)
    assert (uav.x, uav.y, uav.z, uav.vx, uav.vy) == (5.0, 4.0, -12.0, 0.0, 0.0)


def test_follow_closes_in_at_the_speed_limit_then_sits_above() -> None:
    cfg = UavConfig(mode="follow", altitude=15.0, max_speed=8.0)
    uav = initial_uav(cfg, (0.0, 0.0))
    assert (uav.x, uav.y, uav.z) == (0.0, 0.0, -15.0)
    distances = []
    for _ in range(20):
        before = uav
        uav = uav_step(uav, (6.0, 8.0), cfg, 0.1)
        assert math.hypot(uav.x - before.x, uav.y - before.y) <= 0.8 + 1e-12
        assert math.hypot(uav.vx, uav.vy) <= 8.0 + 1e-9
        distances.append(math.hypot(6.0 - uav.x, 8.0 - uav.y))
    assert distances[0] == 10.0 - 0.8
    assert distances[-1] == 0.0
    assert uav.z == -15.0


def _survey_cfg(spacing: float = 4.0) -> UavConfig:
    return UavConfig(mode="survey", hover_point=(5.0, 5.0), max_speed=8.0,
                     survey_spacing=spacing)


@pytest.mark.parametrize("spacing", [1.0, 3.0, 4.0, 7.5])
def test_the_survey_route_passes_near_every_point(spacing: float) -> None:
    area = MapConfig(width=20.0, height=12.0)
    route = survey_route(_survey_cfg(spacing), area)
    assert route[-1] == (5.0, 5.0)
    rng = np.random.default_rng(0)
    for p in rng.uniform((0.0, 0.0), (area.width, area.height), (200, 2)):
        assert _distance_to_route(route[:-1], p) <= spacing / 2 * math.sqrt(2) + 1e-9


@pytest.mark.parametrize("start", [(1.0, 11.0), (19.0, 1.0), (12.0, 7.0)])
def test_the_survey_begins_over_the_ugv_and_covers_its_corner_first(
        start: tuple[float, float]) -> None:
    area = MapConfig(width=20.0, height=12.0)
    route = survey_route(_survey_cfg(), area, start)
    assert route[0] == start
    # the first lane is the one nearest the start, flown from the nearer end
    corner = (0.0 if start[0] < 10.0 else 20.0, 0.0 if start[1] < 6.0 else 12.0)
    first = route[1]
    assert abs(first[1] - corner[1]) == 2.0
    assert abs(first[0] - corner[0]) == 2.0
    rng = np.random.default_rng(1)
    for p in rng.uniform((0.0, 0.0), (area.width, area.height), (200, 2)):
        assert _distance_to_route(route[1:-1], p) <= 2.0 * math.sqrt(2) + 1e-9


def test_survey_from_origin_ignores_the_ugv() -> None:
    cfg = dataclasses.replace(_survey_cfg(), survey_from="origin")
    area = MapConfig(width=20.0, height=12.0)
    assert survey_route(cfg, area, (19.0, 11.0)) == survey_route(cfg, area)
    assert survey_route(cfg, area)[0] == (2.0, 2.0)


def test_the_surveying_drone_keeps_its_speed_limit_and_ends_on_station() -> None:
    cfg, area = _survey_cfg(), MapConfig(width=10.0, height=10.0)
    route = survey_route(cfg, area)
    uav = initial_uav(cfg, (0.0, 0.0), route)
    assert (uav.x, uav.y) == route[0]
    length = sum(math.dist(a, b) for a, b in zip(route, route[1:], strict=False))
    frames = math.ceil(length / (cfg.max_speed * 0.1)) + 20
    for k in range(1, frames):
        before = uav
        uav = uav_step(uav, (0.0, 0.0), cfg, 0.1, k * 0.1, route)
        assert math.dist((before.x, before.y), (uav.x, uav.y)) <= cfg.max_speed * 0.1 + 1e-9
    assert (uav.x, uav.y) == pytest.approx(cfg.hover_point)


def test_survey_point_walks_the_route_by_arc_length() -> None:
    route = ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0))
    assert survey_point(route, 2.0) == (2.0, 0.0)
    assert survey_point(route, 5.5) == (4.0, 1.5)
    assert survey_point(route, 99.0) == (4.0, 3.0)
