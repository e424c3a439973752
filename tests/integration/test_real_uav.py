"""A real drone's recorded flight drives the observer of a lockstep mission (docs/design.md).

world_sim and ugv_planner run as usual; the observer takes its pose from a real
ArduCopter .tlog (``$COSIM_REAL_TLOG`` or ``../shared/data/``, skipped where absent)
instead of ``uav/mavlink``.
The segment replayed starts at 20 m altitude above the drone's home and heads north-west
out of the 10 x 10 m map, so the footprint first covers the obstacles and then leaves them:
every track must lie in the footprint of the logged pose of its frame.
"""

from __future__ import annotations

import math
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from protocol.scenario import load_scenario, with_overrides
from uav_observer.shell.uav_source import TlogUavSource

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
SENSING_RADIUS = 6.0
START, ORIGIN = 45.0, (5.0, 5.0)
"""Log second 45: climbing through 19 m over home, then heading off north-west at ~3 m/s.
Home is put at the map's centre."""
MARGIN = 2.0
"""How far (m) a track may sit outside its frame's footprint: position noise, coasting
(tracks are kept a few frames after the footprint leaves their obstacle) and the logged
pose's 1 Hz steps."""
MISSION_DEADLINE = 120.0


def test_a_real_tlog_drives_the_observer_of_a_lockstep_mission(
        cosim: Any, log_counts: Callable[[str], dict[str, int]], real_flight_log: Path
        ) -> None:
    scenario = with_overrides(PAPER, {"seed": 2, "sensor.perception": "tracker",
                                      "sensor.sensing_radius": SENSING_RADIUS})
    path = cosim.scenario_file(scenario)
    tap, live = cosim.tap(), cosim.liveliness()
    world = cosim.world(path)
    observer = cosim.start("uav_observer", "uav_observer.process", [
        "--uav-tlog", str(real_flight_log), "--uav-tlog-start", str(START),
        "--uav-origin", f"{ORIGIN[0]},{ORIGIN[1]}"])
    planner = cosim.planner()
    nodes = [world, observer, planner]
    live.wait_alive(["world_sim", "uav_observer", "ugv_planner"], nodes)
    cosim.declare_tester()
    try:
        world.popen.wait(MISSION_DEADLINE)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the mission did not end within {MISSION_DEADLINE:.0f} s")
    assert world.popen.returncode in (0, 3), world.log()  # success or collision

    tap.wait_for(lambda t: len(t.tracks()) >= len(t.truths()) - 1, "a track list per frame",
                 [observer, planner])
    truths, track_lists = tap.truths(), tap.tracks()
    assert "pose source: tlog" in observer.log()
    assert "origin (5.0, 5.0)" in observer.log()

    replay = TlogUavSource(real_flight_log, 1.0, START)
    t_of = {t.tick: t.t for t in truths}
    seen = 0
    for tracks in track_lists:
        uav = replay.pose_at(t_of[tracks.tick])
        cx, cy = uav.x + ORIGIN[0], uav.y + ORIGIN[1]
        for track in tracks.tracks:
            off = math.hypot(track.x - cx, track.y - cy) - SENSING_RADIUS
            assert off <= MARGIN, f"tick {tracks.tick}: track {track.id} {off:.2f} m outside"
            seen += 1
    assert seen > 0, "no tracks at all: the footprint never covered an obstacle"
    # ... and that footprint is not the simulated UAV's (hovering over the hover point):
    # some obstacles it would have seen lie well outside the logged one (so no track there)
    hx, hy = scenario.uav.hover_point
    unseen = 0
    for frame in truths:
        uav = replay.pose_at(frame.t)
        cx, cy = uav.x + ORIGIN[0], uav.y + ORIGIN[1]
        unseen += sum(math.hypot(o.x - hx, o.y - hy) <= SENSING_RADIUS
                      and math.hypot(o.x - cx, o.y - cy) > SENSING_RADIUS + MARGIN + 1.0
                      for o in frame.obstacles)
    assert unseen > 0
    first, last = replay.pose_at(truths[0].t), replay.pose_at(truths[-1].t)
    assert math.hypot(last.x - first.x, last.y - first.y) > 5.0  # the drone flew on
    assert observer.stop() in (0, world.popen.returncode)  # stopped, or ended with the episode
    observed = log_counts(observer.log())
    assert observed["pose_late"] == 0  # a real source never waits for "the frame's pose"
    assert observed["track_lists"] >= len(truths) - 1
