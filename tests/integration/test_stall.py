"""A frozen world_sim in realtime (SIGSTOP for 3 s) must not burst frames on a stale setpoint.

Before the fix world_sim caught up the 30 frames it owed as fast as it could, faster than
the planner can answer, on the setpoint in force before the stall; now it goes on from
the moment it wakes, and brakes, as an autopilot whose setpoint timed out in wall time.
"""

from __future__ import annotations

import math
import signal
import threading
from pathlib import Path
from typing import Any

import pytest

from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
LONG = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"), {
    "obstacles.count": 0, "map.width": 60.0, "ugv.start": [0.0, 5.0],
    "waypoints": [[55.0, 5.0]], "timing.mode": "realtime"})
DT, V = LONG.map.dt, LONG.planner.speed
FREEZE = 3.0
"""Seconds world_sim is stopped: the stimulus, not a synchronisation wait."""
STOP_AT = 20
BLIND_BOUND = V * DT + V**2 / (2 * LONG.ugv.max_acceleration)
"""Metres the UGV may drive across the stall: one frame, then braking at the maximum
deceleration (a catch-up burst drove it 1 s on the old setpoint first: about 3 m)."""


def test_a_stalled_world_sim_continues_from_now(cosim: Any,
                                                log_counts: Any) -> None:
    tap, _live, nodes = cosim.mission(LONG)
    world = nodes["world_sim"]
    tap.wait_for(lambda t: t.last_tick() >= STOP_AT, f"frame {STOP_AT}", list(nodes.values()))

    # the planner is held too, so no fresh setpoint after the stall can move the UGV while
    # the tap's link is still coming back: what is left is the autopilot's own behaviour
    planner = nodes["ugv_planner"]
    planner.signal(signal.SIGSTOP)
    world.signal(signal.SIGSTOP)
    threading.Event().wait(FREEZE)
    world.signal(signal.SIGCONT)
    resumed = tap.last_tick()
    try:
        tap.wait_for(lambda t: t.last_tick() >= resumed + 20, "20 frames after the stall",
                     list(nodes.values()))
    finally:
        planner.signal(signal.SIGCONT)

    truths = {t.tick: t for t in tap.truths()}
    after = sorted(k for k in truths if k >= STOP_AT)
    # The links time out during the stall (1 s lease), so frames right after it are lost
    # to the tap; what matters is how far the UGV went over the gap, with no new setpoint.
    before, first = max(zip(after, after[1:], strict=False), key=lambda p: p[1] - p[0])
    driven = math.dist((truths[before].ugv.x, truths[before].ugv.y),
                       (truths[first].ugv.x, truths[first].ugv.y))
    assert driven <= BLIND_BOUND
    world.stop()
    assert log_counts(world.log())["stalls"] >= 1
    assert "late: continuing from now" in world.log()
