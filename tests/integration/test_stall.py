"""Wall-clock stalls (SIGSTOP for 3 s) of one process.

Realtime: a frozen world_sim must not burst frames on a stale setpoint. Before the fix
world_sim caught up the 30 frames it owed as fast as it could, faster than the planner can
answer, on the setpoint in force before the stall; now it goes on from the moment it
wakes, and brakes, as an autopilot whose setpoint timed out in wall time.

Lockstep: a stall of any process changes nothing in simulation time. World_sim waits for
frame k's setpoint however long it takes, the planner waits for frame k's tracks instead
of stopping, and frames lost on a link that dropped meanwhile (the 1 s lease) come again.
"""

from __future__ import annotations

import math
import re
import signal
import threading
from pathlib import Path
from typing import Any

import pytest

from protocol.messages import PlanState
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


# ------------------------------------------------------------------ lockstep

MISSION = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"), {
    "obstacles.count": 6, "map.width": 40.0, "ugv.start": [0.0, 5.0],
    "waypoints": [[36.0, 5.0]], "timing.mode": "lockstep"})
"""Long enough (about 180 frames) to stall in the middle; obstacles make the plans (and so
the trajectory) depend on every track list."""
STALL_AT = 40
"""Frame after which a process is stopped."""
_DIGEST = re.compile(r"trajectory digest ([0-9a-f]{64})")


def _episode(cosim: Any, prefix: str, stalled: str | None
             ) -> tuple[str, int, list[PlanState], dict[str, Any]]:
    """One lockstep run, ``stalled`` SIGSTOPped for FREEZE s at STALL_AT: world_sim's
    trajectory digest, its exit status, the plans the tap saw and the nodes."""
    tap, live, nodes = cosim.mission(MISSION, run=f"{cosim.run}-{prefix}", prefix=prefix)
    every = list(nodes.values())
    world = nodes["world_sim"]
    if stalled is not None:
        tap.wait_for(lambda t: t.last_tick() >= STALL_AT, f"frame {STALL_AT}", every)
        assert world.running, "the mission ended before the stall: make it longer"
        nodes[stalled].signal(signal.SIGSTOP)
        threading.Event().wait(FREEZE)
        nodes[stalled].signal(signal.SIGCONT)
        # every process is back (its token, dropped at the 1 s lease, comes again)
        live.wait_alive(list(nodes), every)
        for node in every:
            node.check_running()
    status = world.popen.wait(timeout=120.0)
    match = _DIGEST.search(world.log())
    assert match is not None, world.log()
    return match.group(1), status, tap.plans(), nodes


@pytest.mark.parametrize("stalled", ["world_sim", "uav_observer", "ugv_planner"])
def test_a_stall_in_lockstep_changes_nothing(cosim: Any, log_counts: Any,
                                             stalled: str) -> None:
    """SIGSTOP for FREEZE s of any process: the same trajectory as the clean run, every
    process alive through it, no failsafe stop, and world_sim does not take its own stall
    for a missing setpoint."""
    clean, clean_status, _plans, _nodes = _episode(cosim, "clean-", None)
    digest, status, plans, nodes = _episode(cosim, "stall-", stalled)
    assert (digest, status) == (clean, clean_status)
    assert plans
    assert all(p.case >= 1 for p in plans)
    planner_log, world_log = nodes["ugv_planner"].log(), nodes["world_sim"].log()
    assert "failsafe at tick" not in planner_log
    if stalled == "world_sim":
        assert "no setpoint for tick" not in world_log
    else:  # the wait is said, in the process that waits
        assert "no setpoint for tick" in world_log
    nodes["ugv_planner"].stop()
    assert log_counts(nodes["ugv_planner"].log())["lockstep_waits"] >= (
        stalled == "uav_observer")
