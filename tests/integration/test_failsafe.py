"""Failsafes across process boundaries: losing the observer, the planner, a frozen observer.

The mission is long and empty (no obstacles, a 55 m straight leg at 2 m/s), so the UGV
cruises at exactly (2, 0) m/s when a process is taken away at frame ``KILL_AT`` and the
episode is far from over while the test watches the truth stream.
"""

from __future__ import annotations

import math
import signal
from pathlib import Path
from typing import Any

import pytest

from protocol.messages import PlanState, WorldTruth
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
LONG = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"), {
    "obstacles.count": 0, "map.width": 60.0, "ugv.start": [0.0, 5.0],
    "waypoints": [[55.0, 5.0]], "ugv.model": "rover"})
"""The rover brakes at a known deceleration, so the failsafe's stop can be checked frame by
frame (the kinematic body stops at once: tests/unit/world_sim/test_ugv.py)."""
DT = LONG.map.dt
V, A = LONG.planner.speed, LONG.ugv.max_acceleration
KILL_AT = 20
"""Frame after which a process is taken away: the UGV reached its cruise speed at 10."""
LATE_KILL_AT = 100
STALL = LATE_KILL_AT * DT
"""The stall (s) a world_sim pacing from frame 0 would add after losing the planner."""
REACTION_FRAMES = 3
"""The planner commands a stop within this many frames of losing its tracks."""
BRAKE_FRAMES = math.ceil(V / A / DT - 1e-9)
"""Frames from V to rest at the autopilot's deceleration A (V / A seconds)."""
TIMEOUT_FRAMES = round(LONG.ugv.setpoint_timeout / DT)
SLOW = 1e-3
"""Speed tolerance (m/s) of the deterministic lockstep physics."""


def speed(truth: WorldTruth) -> float:
    return math.hypot(truth.ugv.vx, truth.ugv.vy)


def first_failsafe(plans: list[PlanState]) -> PlanState | None:
    return next((p for p in plans if p.case == -1), None)


def assert_brakes_at_max_deceleration(speeds: dict[int, float], first: int) -> None:
    """From truth ``first`` on, the speed falls by A dt per frame to 0 and stays there."""
    v0 = speeds[first]
    assert v0 == pytest.approx(V, abs=SLOW)
    for k in range(1, BRAKE_FRAMES + 1):
        assert speeds[first + k] == pytest.approx(max(0.0, v0 - k * A * DT), abs=SLOW), k
    assert all(v < SLOW for tick, v in speeds.items() if tick >= first + BRAKE_FRAMES)


def test_observer_loss_commands_a_stop_and_a_new_observer_resumes(cosim: Any) -> None:
    tap, live, nodes = cosim.mission(LONG)
    world, observer, planner = nodes["world_sim"], nodes["uav_observer"], nodes["ugv_planner"]
    tap.wait_for(lambda t: t.last_tick() >= KILL_AT, f"frame {KILL_AT}", list(nodes.values()))

    observer.kill()
    kill_tick = tap.last_tick()
    live.wait_gone("uav_observer")
    at_rest = kill_tick + REACTION_FRAMES + BRAKE_FRAMES
    tap.wait_for(lambda t: t.last_tick() >= at_rest + 3, f"frame {at_rest + 3}",
                 [world, planner])

    plans = tap.plans()
    first = first_failsafe(plans)
    assert first is not None, "the planner never commanded a failsafe stop"
    assert first.tick <= kill_tick + REACTION_FRAMES
    assert all(p.case >= 1 for p in plans if p.tick < first.tick)
    assert all(p.case == -1 and p.vx == p.vy == 0.0 for p in plans if p.tick >= first.tick)
    stops = [c for c in tap.setpoints(DT) if c.tick >= first.tick]
    assert stops
    assert all(c.vx == c.vy == 0.0 for c in stops)
    speeds = {t.tick: speed(t) for t in tap.truths()}
    # the stop command answers frame first.tick: the next frame is the first one slower
    assert_brakes_at_max_deceleration(speeds, first.tick)
    assert first.tick + BRAKE_FRAMES <= at_rest

    restart_tick = tap.last_tick()
    new_observer = cosim.observer(name="uav_observer_2")  # fetches world/scenario
    live.wait_alive(["uav_observer"], [new_observer, world, planner])

    def resumed(t: Any) -> bool:
        moving = any(tr.tick > restart_tick and speed(tr) > 1.0 for tr in t.truths())
        return moving and any(p.tick > restart_tick and p.case >= 1 for p in t.plans())

    tap.wait_for(resumed, "a resumed plan and a moving UGV", [new_observer, world, planner])
    after = [p for p in tap.plans() if p.tick > restart_tick]
    back = next(p for p in after if p.case >= 1)
    assert math.hypot(back.vx, back.vy) > 0.0
    assert all(p.case == -1 for p in after if p.tick < back.tick)
    assert "failsafe cleared" in planner.log()


def test_planner_loss_brakes_the_ugv_after_the_setpoint_timeout(cosim: Any) -> None:
    tap, live, nodes = cosim.mission(LONG)
    world, observer, planner = nodes["world_sim"], nodes["uav_observer"], nodes["ugv_planner"]
    # late enough that lockstep is far ahead of the wall clock (10 s of frames in ~1 s)
    tap.wait_for(lambda t: t.last_tick() >= LATE_KILL_AT, f"frame {LATE_KILL_AT}",
                 list(nodes.values()))

    planner.kill()
    live.wait_gone("ugv_planner")
    last = tap.setpoints(DT)[-1]
    assert (last.vx, last.vy) == (V, 0.0)
    done = last.tick + TIMEOUT_FRAMES + BRAKE_FRAMES + 5
    tap.wait_for(lambda t: t.last_tick() >= done, f"frame {done}", [world, observer])

    truths = {t.tick: t for t in tap.truths()}
    # Without a planner world_sim paces at wall time (dt per frame) from the loss on, not
    # from frame 0: a run ahead of the clock (LATE_KILL_AT frames in about a second) does
    # not stall for the ~LATE_KILL_AT dt it is ahead. world_sim's own stamps tell.
    span = (truths[done].stamp_ns - truths[last.tick].stamp_ns) / 1e9
    assert span < (done - last.tick) * DT + STALL / 2
    # The setpoint stays in force for setpoint_timeout of simulated time: cruise unchanged.
    for tick in range(last.tick + 1, last.tick + TIMEOUT_FRAMES + 1):
        assert (truths[tick].ugv.vx, truths[tick].ugv.vy) == (V, 0.0), tick
    # Then the autopilot brakes at A. The first slower frame is timeout + 2 frames after
    # the last setpoint (world_sim may have received one frame more or less than the tap).
    brake = next(k for k in sorted(truths) if k > last.tick and speed(truths[k]) < V - SLOW)
    expected = last.tick + TIMEOUT_FRAMES + 2
    assert expected - 1 <= brake <= expected + 1
    assert_brakes_at_max_deceleration({k: speed(t) for k, t in truths.items()}, brake - 1)
    assert world.running


def test_frozen_observer_is_noticed(cosim: Any) -> None:
    tap, live, nodes = cosim.mission(LONG)
    world, observer, planner = nodes["world_sim"], nodes["uav_observer"], nodes["ugv_planner"]
    tap.wait_for(lambda t: t.last_tick() >= KILL_AT, f"frame {KILL_AT}", list(nodes.values()))

    observer.signal(signal.SIGSTOP)
    stop_tick = tap.last_tick()
    tap.wait_for(lambda t: first_failsafe(t.plans()) is not None, "a failsafe plan",
                 [world, planner], timeout=10.0)
    first = first_failsafe(tap.plans())
    assert first is not None
    # The frozen observer's last track lists were sent before it stopped; under load the
    # tap may see them (and the truths) later than the planner, so the reaction is
    # measured from the last frame with tracks, not from the tap's newest truth.
    last_tracked = max(t.tick for t in tap.tracks())
    assert stop_tick - REACTION_FRAMES <= last_tracked
    assert first.tick <= last_tracked + REACTION_FRAMES
    # A frozen process keeps its liveliness token until the 1 s lease: the planner notices
    # the missing tracks (a lockstep wait bound) or the lease expiring, whichever is first.
    reasons = (f"failsafe at tick {first.tick}: tracks stale",
               f"failsafe at tick {first.tick}: observer lost")
    tap.wait_for(lambda t: any(r in planner.log() for r in reasons), "the failsafe log line",
                 [world, planner], timeout=10.0)

    observer.signal(signal.SIGCONT)
    tap.wait_for(lambda t: any(p.tick > first.tick and p.case >= 1 for p in t.plans()),
                 "a resumed plan", [world, observer, planner])
    stopped = [p for p in tap.plans() if p.tick >= first.tick]
    back = next(p for p in stopped if p.case >= 1)
    assert all(p.case == -1 and p.vx == p.vy == 0.0 for p in stopped if p.tick < back.tick)
