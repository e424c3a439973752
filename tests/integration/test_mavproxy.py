"""MAVProxy (headless) between world_sim and a plain pymavlink ground station.

world_sim -> ``udpout`` -> MAVProxy ``--master udpin`` -> ``--out udpout`` -> the station,
as users chain them. The station sees both vehicles' heartbeats with their types, arms
the rover through MAVProxy and gets the ACK, reads the parameters, is told UNSUPPORTED
for return-to-launch and gets a STATUSTEXT for a position-only setpoint.
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
DEADLINE = 30.0
MAVPROXY = shutil.which("mavproxy.py")


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def receive(conn: Any, what: str, match: Any) -> Any:
    """The first message for which ``match(msg)`` holds, within DEADLINE (else fail)."""
    deadline = time.monotonic() + DEADLINE
    while time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.2)
        if msg is not None and match(msg):
            return msg
    pytest.fail(f"no {what} within {DEADLINE:.0f} s")


@pytest.fixture
def mavproxy(tmp_path: Path) -> Any:
    """Start MAVProxy between two fresh UDP ports: (its master port, its out port)."""
    if MAVPROXY is None:
        pytest.skip("mavproxy.py is not installed (the [interop] extra)")
    master, out = free_udp_port(), free_udp_port()
    log = (tmp_path / "mavproxy.log").open("wb")
    popen = subprocess.Popen(
        [sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{master}",
         f"--out=udpout:127.0.0.1:{out}", "--daemon", "--non-interactive", "--no-state",
         "--mav20", "--source-system=250", "--default-modules=link"],
        cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
        start_new_session=True)
    try:
        yield master, out
    finally:
        popen.terminate()
        popen.wait(10)
        log.close()


def test_a_ground_station_behind_mavproxy_sees_both_vehicles_and_arms_the_rover(
        cosim: Any, mavproxy: tuple[int, int], monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("MAVLINK20", "MAVLINK_DIALECT"):  # mavutil sets them process-wide
        monkeypatch.delenv(name, raising=False)
    from pymavlink import mavutil

    master, out = mavproxy
    paper = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
    scenario = with_overrides(paper, {"obstacles.count": 0, "timing.mode": "realtime",
                                      "map.timeout_per_metre": 10.0})
    world = cosim.start("world_sim", "world_sim.process", [
        "--scenario", str(cosim.scenario_file(scenario)), "--listen", "tcp/127.0.0.1:0",
        "--wait-for", "", "--mavlink-out", f"udpout:127.0.0.1:{master}"])
    station = mavutil.mavlink_connection(f"udpin:127.0.0.1:{out}", dialect="common",
                                         source_system=255, source_component=190)
    try:
        m = station.mav
        types: dict[int, int] = {}
        receive(station, "heartbeats of systems 1 and 2", lambda msg: msg.get_type() ==
                "HEARTBEAT" and types.setdefault(msg.get_srcSystem(), msg.type) is not None
                and {1, 2} <= set(types))
        assert types[1] == mavutil.mavlink.MAV_TYPE_GROUND_ROVER
        assert types[2] == mavutil.mavlink.MAV_TYPE_QUADROTOR

        def ack_of(command: int) -> Any:
            return receive(station, f"COMMAND_ACK of {command}", lambda msg: msg.get_type()
                           == "COMMAND_ACK" and msg.command == command
                           and msg.get_srcSystem() == 1)

        arm = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        m.command_long_send(1, 1, arm, 0, 1, 0, 0, 0, 0, 0, 0)
        assert ack_of(arm).result == mavutil.mavlink.MAV_RESULT_ACCEPTED
        receive(station, "an armed heartbeat", lambda msg: msg.get_type() == "HEARTBEAT"
                and msg.get_srcSystem() == 1
                and msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        rtl = mavutil.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
        m.command_long_send(1, 1, rtl, 0, 0, 0, 0, 0, 0, 0, 0)
        assert ack_of(rtl).result == mavutil.mavlink.MAV_RESULT_UNSUPPORTED

        m.param_request_list_send(1, 1)
        param = receive(station, "a PARAM_VALUE", lambda msg: msg.get_type() == "PARAM_VALUE"
                        and msg.get_srcSystem() == 1)
        assert param.param_count >= 3

        position_only = 0b110111111000
        m.set_position_target_local_ned_send(0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                                             position_only, 3, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        text = receive(station, "a STATUSTEXT", lambda msg: msg.get_type() == "STATUSTEXT"
                       and msg.get_srcSystem() == 1)
        assert "setpoint rejected" in text.text
    finally:
        station.close()
    assert world.stop() == 130
    counts = world.counts()
    assert counts["rejected_setpoints"] == 1
    assert "rejected setpoint (1 so far): mavlink: type_mask 0x0df8" in world.log()
