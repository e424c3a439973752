"""``ugv-planner --vehicle-link`` drives world_sim's rover over UDP, tracker in the loop.

world_sim exposes the vehicles with ``--mavlink-out udpout:...``; the planner listens on
that port and commands the rover there, so nothing of the rover travels on the Zenoh
command key (a tap checks). Realtime, one obstacle, the UAV's tracks on Zenoh as usual.
When world_sim ends, the planner sees the vehicle's heartbeat go and commands a stop.
Signed, both hold the same ``--mavlink-key`` and world_sim obeys only signed frames.
"""

from __future__ import annotations

import socket
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

from protocol.scenario import load_scenario, with_overrides
from protocol.shell.signing_key import new_key_file

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
MISSION_DEADLINE = 60.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@pytest.mark.parametrize("signed", [False, True])
def test_the_planner_drives_world_sims_rover_over_a_udp_link(cosim: Any, signed: bool,
                                                             tmp_path: Path) -> None:
    port = free_udp_port()
    key = ["--mavlink-key", str(new_key_file(tmp_path / "mavlink.key"))] if signed else []
    paper = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
    scenario = with_overrides(paper, {"seed": 1, "obstacles.count": 1,
                                      "timing.mode": "realtime",
                                      "sensor.perception": "tracker"})
    path = cosim.scenario_file(scenario)
    tap, live = cosim.tap(), cosim.liveliness()
    world = cosim.start("world_sim", "world_sim.process", [
        "--scenario", str(path), "--listen", "tcp/127.0.0.1:0",
        "--wait-for", "uav_observer,ugv_planner,tester",
        "--mavlink-out", f"udpout:127.0.0.1:{port}", *key])
    observer = cosim.observer()
    planner = cosim.start("ugv_planner", "ugv_planner.process",
                          ["--vehicle-link", f"udpin:127.0.0.1:{port}", *key])
    live.wait_alive(["world_sim", "uav_observer", "ugv_planner"], [world, observer, planner])
    cosim.declare_tester()
    try:
        assert world.popen.wait(MISSION_DEADLINE) == 0, world.log()  # reached the goal
    except subprocess.TimeoutExpired:
        pytest.fail(f"the mission did not end within {MISSION_DEADLINE:.0f} s")

    assert tap.payloads(cosim.keys.ugv_command) == []  # all of it went over UDP
    assert len(tap.tracks()) > 0
    world_counts = world.counts()
    assert world_counts["setpoints"] > 0.8 * tap.last_tick()
    assert world_counts["forged"] == world_counts["rejected_setpoints"] == 0
    if signed:
        assert world_counts["unsigned"] == world_counts["bad_signature"] == 0
        assert world_counts["replayed"] == 0
    deadline = time.monotonic() + 30.0
    while "vehicle heartbeat lost" not in planner.log() and time.monotonic() < deadline:
        planner.check_running()
        time.sleep(0.05)  # polling the log for the failsafe line, not synchronising
    assert "vehicle heartbeat lost for 3 s" in planner.log()
    assert "failsafe at tick" in planner.log()
    assert "refused OFFBOARD" not in planner.log()  # DO_SET_MODE OFFBOARD was ACCEPTED
    assert "no COMMAND_ACK for DO_SET_MODE" not in planner.log()
    assert planner.stop() == 0
    assert planner.counts()["telemetry"] > 0.8 * tap.last_tick()
