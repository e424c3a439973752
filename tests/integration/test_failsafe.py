"""Failsafes across process boundaries: losing the observer, the planner, a frozen observer.

The mission is long and empty (no obstacles, a 55 m straight leg at 2 m/s), so the UGV
cruises at exactly (2, 0) m/s when a process is taken away at frame ``KILL_AT`` and the
episode is far from over while the test watches the truth stream.

Realtime keeps the wall-clock failsafes (stale tracks, a lost observer: the planner stops
the UGV; a lost planner: the autopilot's setpoint timeout brakes it). Lockstep has none (a
stall changes nothing in simulation time, tests/integration/test_stall.py): a process
that died is waited for, a new one takes over where it left off, and world_sim ends a run
whose planner stays away with exit 5 after ``--give-up`` s.
"""

from __future__ import annotations

import math
import signal
import sys
from pathlib import Path
from typing import Any

import pytest

from protocol.errors import ExitCode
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
REALTIME = with_overrides(LONG, {"timing.mode": "realtime"})
REACTION_FRAMES = 3 + math.ceil(REALTIME.timing.tracks_stale / DT)
"""Realtime: the planner commands a stop within this many frames of its last tracks."""
GIVE_UP = 3.0
"""world_sim's ``--give-up`` (s) in the planner-loss test."""
BRAKE_FRAMES = math.ceil(V / A / DT - 1e-9)
"""Frames from V to rest at the autopilot's deceleration A (V / A seconds)."""
TIMEOUT_FRAMES = round(LONG.ugv.setpoint_timeout / DT)
SLOW = 1e-3
"""Speed tolerance (m/s) of the deterministic lockstep physics."""


def speed(truth: WorldTruth) -> float:
    return math.hypot(truth.ugv.vx, truth.ugv.vy)


def first_failsafe(plans: list[PlanState]) -> PlanState | None:
    return next((p for p in plans if p.case == -1), None)


def test_lockstep_waits_for_a_lost_observer_and_a_new_one_takes_over(cosim: Any) -> None:
    tap, live, nodes = cosim.mission(LONG)
    world, observer, planner = nodes["world_sim"], nodes["uav_observer"], nodes["ugv_planner"]
    tap.wait_for(lambda t: t.last_tick() >= KILL_AT, f"frame {KILL_AT}", list(nodes.values()))

    observer.kill()
    live.wait_gone("uav_observer")
    tap.wait_for(lambda t: "waiting for the tracks of tick" in planner.log(),
                 "the planner saying it waits", [world, planner])
    tap.wait_for(lambda t: "no setpoint for tick" in world.log(),
                 "world_sim saying it waits", [world, planner])
    waited = tap.last_tick()
    # world_sim did not step without the planner's answer: no frame after the last setpoint's
    assert waited <= max(c.tick for c in tap.setpoints(DT)) + 1

    new_observer = cosim.observer(name="uav_observer_2")  # fetches world/scenario
    live.wait_alive(["uav_observer"], [new_observer, world, planner])
    # the frame waited on comes again (world_sim sends it while it waits): the new
    # observer answers it and the run goes on where it stopped
    tap.wait_for(lambda t: t.last_tick() >= waited + 20, f"frame {waited + 20}",
                 [new_observer, world, planner])
    assert not any(p.case == -1 for p in tap.plans())
    speeds = {t.tick: speed(t) for t in tap.truths()}
    assert speeds[waited + 20] == pytest.approx(V, abs=SLOW)  # never braked
    assert "failsafe at tick" not in planner.log()


def test_lockstep_ends_the_run_when_the_planner_stays_away(cosim: Any) -> None:
    path = cosim.scenario_file(LONG)
    tap, live = cosim.tap(), cosim.liveliness()
    nodes = {"world_sim": cosim.start("world_sim", "world_sim.process", [
                 "--scenario", str(path), "--listen", "tcp/127.0.0.1:0",
                 "--wait-for", "uav_observer,ugv_planner,tester", "--give-up", str(GIVE_UP)]),
             "uav_observer": cosim.observer(), "ugv_planner": cosim.planner()}
    live.wait_alive(list(nodes), list(nodes.values()))
    cosim.declare_tester()
    world, observer, planner = nodes["world_sim"], nodes["uav_observer"], nodes["ugv_planner"]
    tap.wait_for(lambda t: t.last_tick() >= KILL_AT, f"frame {KILL_AT}", list(nodes.values()))

    planner.kill()
    assert world.popen.wait(timeout=60.0) == ExitCode.PEER_UNAVAILABLE
    assert "(--give-up): the planner is gone, ending the run" in world.log()
    last = max(c.tick for c in tap.setpoints(DT))
    assert max(t.tick for t in tap.truths()) <= last + 1  # no frame without its setpoint
    assert observer.running or observer.popen.returncode == ExitCode.PEER_UNAVAILABLE


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "soon"])
def test_a_bad_give_up_is_refused_in_one_line(value: str, tmp_path: Any) -> None:
    import subprocess

    done = subprocess.run([sys.executable, "-m", "world_sim.process", "--scenario",
                           str(ROOT / "compose" / "scenarios" / "paper.toml"),
                           "--give-up", value], capture_output=True, text=True, timeout=60)
    assert done.returncode == ExitCode.BAD_INPUT
    assert "--give-up" in done.stderr
    assert "Traceback" not in done.stderr


def test_realtime_planner_loss_brakes_the_ugv_after_the_setpoint_timeout(cosim: Any) -> None:
    tap, live, nodes = cosim.mission(REALTIME)
    world, observer, planner = nodes["world_sim"], nodes["uav_observer"], nodes["ugv_planner"]
    tap.wait_for(lambda t: t.last_tick() >= KILL_AT, f"frame {KILL_AT}", list(nodes.values()))

    planner.kill()
    live.wait_gone("ugv_planner")
    last = max(c.tick for c in tap.setpoints(DT))
    at_rest = last + TIMEOUT_FRAMES + BRAKE_FRAMES + 5
    tap.wait_for(lambda t: t.last_tick() >= at_rest, f"frame {at_rest}", [world, observer])
    speeds = {t.tick: speed(t) for t in tap.truths()}
    # the setpoint stays in force for the timeout (wall time at speed 1), then it brakes
    assert speeds[last + TIMEOUT_FRAMES // 2] == pytest.approx(V, abs=SLOW)
    assert all(v < SLOW for k, v in speeds.items() if k >= at_rest)
    assert world.running


def test_realtime_frozen_observer_stops_the_ugv_until_it_resumes(cosim: Any) -> None:
    tap, live, nodes = cosim.mission(REALTIME)
    world, observer, planner = nodes["world_sim"], nodes["uav_observer"], nodes["ugv_planner"]
    tap.wait_for(lambda t: t.last_tick() >= KILL_AT, f"frame {KILL_AT}", list(nodes.values()))

    observer.signal(signal.SIGSTOP)
    try:
        tap.wait_for(lambda t: first_failsafe(t.plans()) is not None, "a failsafe plan",
                     [world, planner])
        first = first_failsafe(tap.plans())
        assert first is not None
        last_tracked = max(t.tick for t in tap.tracks())
        assert first.tick <= last_tracked + REACTION_FRAMES
        reasons = (f"failsafe at tick {first.tick}: tracks stale",
                   f"failsafe at tick {first.tick}: observer lost")
        tap.wait_for(lambda t: any(r in planner.log() for r in reasons),
                     "the failsafe log line", [world, planner])
    finally:
        observer.signal(signal.SIGCONT)
    tap.wait_for(lambda t: any(p.tick > first.tick and p.case >= 1 for p in t.plans()),
                 "a resumed plan", [world, observer, planner])
    stopped = [p for p in tap.plans() if p.tick >= first.tick]
    back = next(p for p in stopped if p.case >= 1)
    assert all(p.case == -1 and p.vx == p.vy == 0.0 for p in stopped if p.tick < back.tick)
    assert "failsafe cleared" in planner.log()
