"""The helper drone's body: hover at altitude, or follow the UGV within its speed limit."""

from __future__ import annotations

import math

from protocol.scenario import UavConfig
from world_sim import initial_uav, uav_step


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
