"""A fleet as processes: every vehicle its own process over real Zenoh, equal to in-process.

A 5-UGV, 2-UAV lockstep episode (a small map, so it is short) runs three times at once
with ``cosim up``: world_sim, five ``ugv-planner --vehicle``, two ``uav-observer
--vehicle`` and the fuser of the one UGV both drones serve. Each run's fleet digest (every
frame's per-vehicle states and every event: world_sim.fleet_world.FleetDigest) equals
the in-process fleet episode's, and so do the per-vehicle outcomes it prints. What the
processes do not run yet is refused in one line with exit 2.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from compose.run.fleet_inprocess import run_fleet_episode
from compose.run.fleet_up import fleet_children
from protocol.fleet import planner_system
from protocol.mavlink import MavlinkWriter
from protocol.messages import VelocityCommand
from protocol.scenario import load_scenario
from world_sim.shell.fleet_node import default_waits

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
SMALL_FLEET = """
name = "fleet-small"
seed = 3

[map]
width = 10.0
height = 10.0

[obstacles]
count = 4

[planner]
name = "sampling"

[sensor]
perception = "tracker"
sensing_radius = 7.0

[[ugvs]]
id = "a"
start = [0.0, 0.0]
goal = [10.0, 10.0]

[[ugvs]]
id = "b"
start = [10.0, 0.0]
goal = [0.0, 10.0]

[[ugvs]]
id = "c"
start = [0.0, 5.0]
goal = [10.0, 5.0]

[[ugvs]]
id = "d"
start = [5.0, 0.0]
goal = [5.0, 10.0]

[[ugvs]]
id = "e"
start = [10.0, 10.0]
goal = [0.0, 0.0]

[[uavs]]
id = "west"
hover_point = [2.5, 5.0]
serves = ["a", "b", "c"]

[[uavs]]
id = "east"
hover_point = [7.5, 5.0]
serves = ["c", "d", "e"]
"""
"""The paper's fleet shrunk to 10 x 10 m and 4 obstacles: the robots' paths still meet
in the middle, and UGV c, served by both drones, plans on their fused lists."""
_DIGEST = re.compile(r"fleet digest ([0-9a-f]{64})")
_VEHICLE = re.compile(r"^  (\w+): outcome=(\w+) time=([0-9.]+)s", re.MULTILINE)


def _cosim(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "compose", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_a_fleet_as_processes_equals_in_process_three_times(tmp_path: Path) -> None:
    path = tmp_path / "fleet-small.toml"
    path.write_text(SMALL_FLEET)
    runs = [_cosim("up", str(path), "--quiet", "--log-dir", str(tmp_path / f"run{i}"))
            for i in range(3)]
    twin = run_fleet_episode(load_scenario(path))  # while the processes run
    outs = [p.communicate(timeout=240)[0] for p in runs]
    for p, out in zip(runs, outs, strict=True):
        assert p.returncode == 0, out
    digests = [_DIGEST.findall(out) for out in outs]
    assert digests == [[twin.trajectory]] * 3, "\n\n".join(outs)
    expected = [(v.id, v.outcome, f"{v.time:.1f}") for v in twin.vehicles]
    for out in outs:
        assert _VEHICLE.findall(out) == expected, out
    for i in range(3):  # every process logged, and logged its counts at the end
        logs = sorted(p.stem for p in (tmp_path / f"run{i}").glob("*.log"))
        assert logs == ["uav_observer-east", "uav_observer-west", "ugv_observer-c",
                        *(f"ugv_planner-{v}" for v in "abcde"), "world_sim"]
        for log in (tmp_path / f"run{i}").glob("*.log"):
            assert " counts {" in log.read_text(), log


def test_another_ugvs_planner_on_a_command_key_is_counted_as_forged_and_changes_nothing(
        cosim: Any, tmp_path: Path) -> None:
    """Without --secure anyone may put on ``ugv/a/mavlink/command``; UGV a's autopilot
    obeys only the planner that armed it, so frames from UGV b's planner's MAVLink system
    (real MAVLink bytes, full-speed setpoints for the frame being waited on) are dropped
    and counted, and the episode is the in-process one."""
    path = tmp_path / "fleet-small.toml"
    path.write_text(SMALL_FLEET)
    scenario = load_scenario(path)
    world = cosim.start("world_sim", "world_sim.process", [
        "--scenario", str(path), "--listen", "tcp/127.0.0.1:0",
        "--wait-for", ",".join([*default_waits(scenario), "tester"])])
    nodes = [world] + [cosim.start(name, module, own)
                       for name, module, own in fleet_children(scenario)]
    tap = cosim.tap()
    cosim.liveliness().wait_alive([n.name for n in nodes], nodes)
    cosim.declare_tester()
    forger = MavlinkWriter(planner_system(1), 191)  # UGV b's planner
    command = cosim.keys.of_vehicles("a").ugv_command
    for tick in range(20):
        tap.wait_for(lambda t, k=tick: t.last_tick() >= k, f"frame {tick}", nodes)
        cosim.session.put(command, forger.velocity_setpoint(
            VelocityCommand(tick, tick * scenario.map.dt, 1.5, 1.5), target_system=1))
    assert world.popen.wait(timeout=120) == 0, world.log()
    assert world.counts()["forged"] == 20
    assert _DIGEST.findall(world.log()) == [run_fleet_episode(scenario).trajectory]


def test_a_fleet_setting_the_processes_do_not_run_is_refused_in_one_line(
        tmp_path: Path) -> None:
    path = tmp_path / "fleet-small.toml"
    path.write_text(SMALL_FLEET + "\n[fleet]\nrobots_known = true\n")
    done = subprocess.run([sys.executable, "-m", "compose", "up", str(path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "fleet.robots_known" in lines[0]
    assert "in-process" in lines[0]


@pytest.mark.parametrize(("module", "vehicle", "why"), [
    ("ugv_planner.process", "z", "'z' is not a UGV of 'fleet-small' (a, b, c, d, e)"),
    ("ugv_planner.process", "", "--vehicle: missing"),
    ("uav_observer.process", "a", "'a' is not a drone of 'fleet-small' (west, east)")])
def test_a_vehicle_process_without_its_vehicle_is_refused_in_one_line(
        tmp_path: Path, run_name: str, module: str, vehicle: str, why: str) -> None:
    path = tmp_path / "fleet-small.toml"
    path.write_text(SMALL_FLEET)
    own = ["--vehicle", vehicle] if vehicle else []
    done = subprocess.run([sys.executable, "-m", module, "--scenario", str(path),
                           "--run", run_name, *own], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if " ERROR " in line]
    assert len(errors) == 1, done.stderr
    assert why in errors[0]
