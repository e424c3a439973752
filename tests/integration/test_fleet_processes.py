"""A fleet as processes: every vehicle its own process over real Zenoh, equal to in-process.

A 5-UGV, 2-UAV lockstep episode (a small map, so it is short) runs three times at once
with ``cosim up``: world_sim, five ``ugv-planner --vehicle``, two ``uav-observer
--vehicle`` and the fuser of the one UGV both drones serve. Each run's fleet digest (every
frame's per-vehicle states and every event: world_sim.fleet_world.FleetDigest) equals
the in-process fleet episode's, and so do the per-vehicle outcomes it prints. What the
processes do not run yet is refused in one line with exit 2.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from compose.run.fleet_inprocess import run_fleet_episode
from compose.run.fleet_up import FleetUpResult, up_fleet
from protocol.codec import decode
from protocol.fleet_processes import planner_system, vehicle_processes
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkParser, MavlinkWriter
from protocol.messages import VelocityCommand, WorldTruth
from protocol.scenario import load_scenario
from protocol.shell.certs import LEAVES, make_certs
from protocol.shell.session import TransportOptions, open_session
from tests.fleets import (
    DIGEST,
    ROOT,
    SMALL_FLEET,
    VEHICLE_END,
    start_cosim,
    start_fleet,
    vehicle_ends,
    write_fleet,
)

pytestmark = pytest.mark.integration

REQUEST_MESSAGE = 512
"""MAV_CMD_REQUEST_MESSAGE: world_sim's autopilot ACKs it, whoever armed the UGV."""


def _wait(condition: Callable[[], bool], launcher: threading.Thread,
          timeout: float = 120.0) -> None:
    """Poll ``condition`` until it holds; fail at the deadline or when the run ended."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert launcher.is_alive(), "the run ended first"
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def read_counts(log: str) -> dict[str, int]:
    """The last ``counts {...}`` line of a log, as a dict."""
    line = [x for x in log.splitlines() if " counts {" in x][-1]
    counts: dict[str, int] = ast.literal_eval(line.split(" counts ", 1)[1])
    return counts


def test_a_fleet_as_processes_equals_in_process_three_times(tmp_path: Path) -> None:
    path = write_fleet(tmp_path)
    runs = [start_cosim("up", str(path), "--quiet", "--log-dir", str(tmp_path / f"run{i}"))
            for i in range(3)]
    twin = run_fleet_episode(load_scenario(path))  # while the processes run
    outs = [p.communicate(timeout=240)[0] for p in runs]
    for p, out in zip(runs, outs, strict=True):
        assert p.returncode == 0, out
    digests = [DIGEST.findall(out) for out in outs]
    assert digests == [[twin.trajectory]] * 3, "\n\n".join(outs)
    expected = vehicle_ends(twin)
    for out in outs:
        assert VEHICLE_END.findall(out) == expected, out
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
    path = write_fleet(tmp_path)
    scenario = load_scenario(path)
    nodes = start_fleet(cosim, path, scenario, "tester")
    world = nodes[0]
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
    assert DIGEST.findall(world.log()) == [run_fleet_episode(scenario).trajectory]


def test_under_secure_a_planner_may_not_put_on_another_ugvs_command_key(
        tmp_path: Path, free_port: int) -> None:
    """Under --secure each vehicle's process may put only its own vehicle's keys: a
    session holding UGV b's planner's certificate gets its puts on UGV b's command key
    through (world_sim answers them), while its setpoints on UGV a's are refused at
    world_sim's ingress: none reaches a's autopilot, the episode is the in-process one."""
    path = write_fleet(tmp_path)
    scenario = load_scenario(path)
    certs = tmp_path / "certs"
    make_certs(certs, [*LEAVES, *vehicle_processes(scenario)])
    logs, run = tmp_path / "logs", f"sec-{uuid.uuid4().hex[:8]}"
    done: list[FleetUpResult] = []
    launcher = threading.Thread(target=lambda: done.append(up_fleet(
        scenario, run, log_dir=logs, status=None, secure=certs, port=free_port)))
    launcher.start()
    keys = RunKeys(run)
    ticks: list[int] = []
    acks: list[int] = []
    parser = MavlinkParser()
    rogue = TransportOptions(connect=(f"tls/127.0.0.1:{free_port}",),
                             listen=("tls/127.0.0.1:0",), secure=str(certs),
                             identity="ugv_planner-b", connect_retry=True)
    forger = MavlinkWriter(planner_system(1), 191)
    with open_session(rogue) as session:
        session.declare_subscriber(keys.world_truth, lambda s: ticks.append(
            decode(s.payload.to_bytes(), WorldTruth).tick))
        session.declare_subscriber(keys.of_vehicles("b").ugv_telemetry, lambda s: acks.extend(
            m.command for m in parser.parse(s.payload.to_bytes())
            if m.get_type() == "COMMAND_ACK" and m.target_system == planner_system(1)))
        for tick in range(20):
            _wait(lambda k=tick: max(ticks, default=-1) >= k, launcher)
            session.put(keys.of_vehicles("a").ugv_command, forger.velocity_setpoint(
                VelocityCommand(tick, tick * scenario.map.dt, 1.5, 1.5), target_system=1))
        session.put(keys.of_vehicles("b").ugv_command, forger.command_long(
            REQUEST_MESSAGE, (0.0,), target_system=3))
        _wait(lambda: REQUEST_MESSAGE in acks, launcher)
        launcher.join(timeout=240)
    world = (logs / "world_sim.log").read_text()
    assert len(done) == 1, world
    assert done[0].exit_code == 0, world
    assert read_counts(world)["forged"] == 0
    assert done[0].digest == run_fleet_episode(scenario).trajectory


def test_a_fleet_setting_the_processes_do_not_run_is_refused_in_one_line(
        tmp_path: Path) -> None:
    path = write_fleet(tmp_path, SMALL_FLEET + "\n[fleet]\nrobots_known = true\n")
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
    path = write_fleet(tmp_path)
    own = ["--vehicle", vehicle] if vehicle else []
    done = subprocess.run([sys.executable, "-m", module, "--scenario", str(path),
                           "--run", run_name, *own], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if " ERROR " in line]
    assert len(errors) == 1, done.stderr
    assert why in errors[0]
