"""Lockstep as real processes equals the in-process runner, bit for bit; realtime completes.

The missions are started by the real launcher (``compose.run.launcher.up``), which spawns
world_sim, uav_observer and ugv_planner as OS processes and collects the episode.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from compose.record.foxglove_grid import GRID_TOPIC, read_grid
from compose.run.inprocess import run_episode
from compose.run.launcher import UpResult, up
from protocol.codec import decode
from protocol.keys import RunKeys
from protocol.maps import OccupancyMap, unpack_cells
from protocol.messages import PlanState, WorldTruth
from protocol.scenario import Scenario, load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
SEED = 2
"""Seed 2: ideal perception reaches the goal, the tracker collides (both end in < 90 frames)."""


def trajectory(truths: list[WorldTruth]) -> list[tuple[Any, ...]]:
    return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy, t.obstacles) for t in truths]


def decisions(plans: list[PlanState]) -> list[tuple[Any, ...]]:
    return [(p.tick, p.case, p.most_critical_obstacle, tuple(p.intermediate_target))
            for p in plans]


def recorded_maps(path: Path, key: str) -> tuple[list[OccupancyMap], list[Any]]:
    """The raw ``uav/map`` messages of a recording and its ``/uav/map`` grids' cells."""
    with path.open("rb") as f:
        raw = [decode(m.data, OccupancyMap)
               for _, _, m in make_reader(f).iter_messages(topics=[key])]
    with path.open("rb") as f:
        grids = [read_grid(m.data)
                 for _, _, m in make_reader(f).iter_messages(topics=[GRID_TOPIC])]
    return raw, grids


def launch(scenario: Scenario, run: str, tmp_path: Path,
           show_logs: Callable[[Path], None]) -> UpResult:
    show_logs(tmp_path)
    return up(scenario, run, status=None, log_dir=tmp_path, start_timeout=60.0)


@pytest.mark.parametrize("perception", ["ideal", "tracker"])
def test_lockstep_processes_equal_the_in_process_twin(
        perception: str, run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    scenario = with_overrides(PAPER, {"seed": SEED, "sensor.perception": perception})
    twin = run_episode(scenario, record=True)
    assert twin.recording is not None

    result = launch(scenario, run_name, tmp_path, show_logs)

    assert result.outcome == twin.outcome
    assert result.exit_codes["world_sim"] == {"success": 0, "collision": 3}[twin.outcome]
    seen = result.collector
    assert trajectory(seen.truths) == trajectory(twin.recording.truths)
    # one plan per frame; the planner also answers the final frame after the episode ends
    frames = twin.ticks
    assert len(seen.plans) in (frames, frames + 1)
    assert decisions(seen.plans[:frames]) == decisions(twin.recording.plans)
    assert [len(t.tracks) for t in seen.tracks[:frames]] == [
        len(t.tracks) for t in twin.recording.tracks]
    world = log_counts((tmp_path / "world_sim.log").read_text())
    planner = log_counts((tmp_path / "ugv_planner.log").read_text())
    observer = log_counts((tmp_path / "uav_observer.log").read_text())
    assert world["setpoints"] == frames
    assert world["lockstep_timeouts"] == world["dropped"] == world["ignored"] == 0
    assert planner["tracks"] >= frames
    assert planner["dropped"] == 0
    assert observer["track_lists"] >= frames


def test_the_stack_on_unix_sockets_runs_the_episode_of_loopback_tcp(
        run_name: str, tmp_path: Path, show_logs: Callable[[Path], None]) -> None:
    """The same frames over either socket; world_sim keeps its TCP port beside its socket,
    the others only dial sockets, and the run's socket folder goes with the run."""
    scenario = with_overrides(PAPER, {"seed": SEED})
    runs = {}
    for kind in ("unix", "tcp"):
        logs = tmp_path / kind
        show_logs(logs)
        runs[kind] = up(scenario, f"{run_name}-{kind}", status=None, log_dir=logs,
                        sockets=kind)
    assert runs["unix"].outcome == runs["tcp"].outcome == "success"
    assert trajectory(runs["unix"].collector.truths) == trajectory(runs["tcp"].collector.truths)
    assert decisions(runs["unix"].collector.plans) == decisions(runs["tcp"].collector.plans)

    def zenoh_line(kind: str, name: str) -> str:
        return next(line for line in (tmp_path / kind / f"{name}.log").read_text().splitlines()
                    if " zenoh peer: " in line)

    world = zenoh_line("unix", "world_sim")
    socket = re.search(r"'unixsock-stream/(\S+)/world_sim\.sock'", world)
    assert socket is not None
    assert "'tcp/127.0.0.1:" in world
    assert not Path(socket.group(1)).exists()  # the folder went with the run
    for name in ("uav_observer", "ugv_planner"):
        line = zenoh_line("unix", name)
        assert f"connecting to ['unixsock-stream/{socket.group(1)}/world_sim.sock']" in line
        assert "tcp/" not in line
        assert "unixsock" not in zenoh_line("tcp", name)


def test_realtime_mission_completes(run_name: str, tmp_path: Path,
                                    show_logs: Callable[[Path], None],
                                    log_counts: Callable[[str], dict[str, int]]) -> None:
    scenario = with_overrides(PAPER, {"seed": SEED, "timing.mode": "realtime",
                                      "timing.speed_factor": 4.0})

    result = launch(scenario, run_name, tmp_path, show_logs)

    assert result.outcome in ("success", "collision")
    truths = result.collector.truths
    assert [t.tick for t in truths] == list(range(len(truths)))
    last = truths[-1]
    if result.outcome == "success":
        goal = scenario.waypoints[-1]
        assert abs(last.ugv.x - goal[0]) < 0.5
        assert abs(last.ugv.y - goal[1]) < 0.5
    else:
        assert any(e.kind == "collision" for e in result.collector.events)
    assert last.t < scenario.timeout
    # the planner drove the UGV on the observer's tracks: nothing it sent was dropped,
    # refused or ignored, and it planned on tracks (case >= 1) as the collector saw
    world = log_counts((tmp_path / "world_sim.log").read_text())
    planner = log_counts((tmp_path / "ugv_planner.log").read_text())
    observer = log_counts((tmp_path / "uav_observer.log").read_text())
    assert world["setpoints"] > 0
    assert world["dropped"] == world["ignored"] == world["rejected_setpoints"] == 0
    assert planner["dropped"] == planner["foreign_tracks"] == planner["time_jumps"] == 0
    assert 0 < planner["tracks"] <= observer["track_lists"]
    assert world["setpoints"] <= planner["setpoints"]
    assert any(p.case >= 1 for p in result.collector.plans)


def test_router_mode_equals_the_in_process_twin(
        run_name: str, tmp_path: Path, show_logs: Callable[[Path], None]) -> None:
    """``cosim up --router``: a Zenoh router process, every process a client of it."""
    scenario = with_overrides(PAPER, {"seed": SEED})
    twin = run_episode(scenario, record=True)
    assert twin.recording is not None
    show_logs(tmp_path)
    result = up(scenario, run_name, router=True, status=None, log_dir=tmp_path)
    assert result.outcome == twin.outcome
    assert result.exit_codes["router"] == 0  # it ran the whole mission and stopped cleanly
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)


@pytest.mark.parametrize("planner", ["sampling", "paper", "orca", "vo"])
def test_lockstep_equals_in_process_on_terrain(
        planner: str, run_name: str, tmp_path: Path, show_logs: Callable[[Path], None]) -> None:
    forest = load_scenario(ROOT / "compose" / "scenarios" / "forest.toml")
    scenario = with_overrides(forest, {"planner.name": planner})
    twin = run_episode(scenario, record=True)
    assert twin.recording is not None

    result = launch(scenario, run_name, tmp_path, show_logs)

    assert result.outcome == twin.outcome
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)


def test_lockstep_equals_in_process_on_the_drones_map(
        run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    """terrain-random as shipped (survey, global path on the drone's map, sampling) with
    ``critical_radius = "auto"`` for the paper planner: maps, densities, replans and the
    chosen r_ca cross Zenoh and the trajectory and decisions equal the in-process run."""
    shipped = load_scenario(ROOT / "compose" / "scenarios" / "terrain-random.toml")
    scenario = with_overrides(shipped, {"seed": 4, "planner.name": "paper",
                                        "planner.params.critical_radius": "auto"})
    twin = run_episode(scenario, record=True)
    assert twin.recording is not None
    assert twin.mapping["replans"] >= 1  # it did plan on the drone's map
    assert twin.recording.maps
    assert twin.recording.densities

    show_logs(tmp_path)
    mcap = tmp_path / "run.mcap"
    result = up(scenario, run_name, record=str(mcap), status=None, log_dir=tmp_path,
                start_timeout=60.0)

    assert result.outcome == twin.outcome
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
    frames = twin.ticks
    assert decisions(result.collector.plans[:frames]) == decisions(twin.recording.plans)
    raw, grids = recorded_maps(mcap, RunKeys(run_name).uav_map)
    assert len(grids) == len(raw) >= len(twin.recording.maps)  # every map drawn as a grid
    for m, (occupied, known) in zip(raw, grids, strict=True):
        assert np.array_equal(occupied, unpack_cells(m.occupied, m.shape))
        assert np.array_equal(known, unpack_cells(m.known, m.shape))
    unstamped = [dataclasses.replace(m, stamp_ns=0) for m in raw]  # stamps are wall clock
    assert unstamped[:len(twin.recording.maps)] == [
        dataclasses.replace(m, stamp_ns=0) for m in twin.recording.maps]
    chosen = [(p.critical_radius, p.density) for p in twin.recording.plans]
    assert [(p.critical_radius, p.density)
            for p in result.collector.plans[:frames]] == chosen
    assert any(d >= 0 for _, d in chosen)  # r_ca was chosen from a density estimate
    planner = log_counts((tmp_path / "ugv_planner.log").read_text())
    observer = log_counts((tmp_path / "uav_observer.log").read_text())
    assert planner["maps"] == observer["maps"] >= len(twin.recording.maps)
    assert planner["survey_late"] == planner["survey_dropped"] == 0


LOSSY_DRONE_LINK = {"links.tracks.loss": 0.4, "links.tracks.burst_length": 4.0,
                    "links.tracks.delay": 0.15, "sensor.latency": 0.3,
                    "planner.wait_while_blind": True}
"""The drone's list lost in bursts and late on its way to the robot, the planner holding
still while its list is blind."""


@pytest.mark.parametrize(("platforms", "extra"), [("onboard", {}), ("fused", {}),
                                                  ("fused", LOSSY_DRONE_LINK),
                                                  ("onboard", {"onboard.model": "lidar"})],
                         ids=["onboard", "fused", "fused-lossy-link", "onboard-lidar"])
def test_lockstep_with_the_robots_own_perception_equals_the_in_process_twin(
        platforms: str, extra: dict[str, object], run_name: str, tmp_path: Path,
        show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    """``onboard.platforms`` onboard / fused: a second observer process on the robot's
    side (``uav-observer --platform ugv``) feeds the planner on ``ugv/tracks``; the
    trajectory and every decision equal the in-process run's, which differ from the
    drone-only run's (so a planner still reading ``uav/tracks`` would fail here)."""
    drone = with_overrides(PAPER, {"seed": SEED, "sensor.perception": "tracker", **extra})
    scenario = with_overrides(drone, {"onboard.platforms": platforms})
    twin = run_episode(scenario, record=True)
    drone_only = run_episode(drone, record=True)
    assert twin.recording is not None
    assert drone_only.recording is not None
    assert decisions(twin.recording.plans) != decisions(drone_only.recording.plans)

    result = launch(scenario, run_name, tmp_path, show_logs)

    assert result.outcome == twin.outcome
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
    frames = twin.ticks
    assert decisions(result.collector.plans[:frames]) == decisions(twin.recording.plans)
    robot = log_counts((tmp_path / "ugv_observer.log").read_text())
    planner = log_counts((tmp_path / "ugv_planner.log").read_text())
    assert robot["track_lists"] >= frames
    if platforms == "fused":
        assert robot["drone_lists"] >= frames
    else:  # the robot's sensor alone: the drone's list is not even subscribed to
        assert robot["drone_lists"] == 0
    assert robot["dropped"] == planner["dropped"] == 0
    assert planner["tracks"] >= frames
    if "links.tracks.loss" in extra:  # the drone's link ends at the robot's observer
        lost = twin.links["links_tracks_lost"]
        assert lost > 0
        # it also senses the final frame, after the episode ended
        assert robot["links_tracks_lost"] in (lost, lost + 1)
