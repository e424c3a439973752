"""NaN, infinite and absurd COMMAND_LONG / COMMAND_INT during a live lockstep run.

An outside sender floods every command the autopilot answers, each parameter NaN, an
infinity or 3.4e38, plus requests to switch the pose stream off, on both of world_sim's
entry points at once: the Zenoh command key and a ``--mavlink-out udpin:`` link. Before
the parameters were checked, the first NaN DO_SET_MODE or REQUEST_MESSAGE ended
world_sim with a ValueError. The outcome that matters is the trajectory: it must equal
the in-process twin's, bit for bit, with every process alive to the end.
"""

from __future__ import annotations

import math
import socket
from pathlib import Path
from typing import Any

import pytest
import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from compose.run.inprocess import run_episode
from protocol.keys import RunKeys
from protocol.mavlink import ARM_DISARM, PLANNER_SYSTEM
from protocol.messages import WorldTruth
from protocol.scenario import load_scenario, with_overrides
from tests.integration.outside import OutsideSession

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                       {"seed": 2})
MAV = mavlink2
COMMANDS = (MAV.MAV_CMD_REQUEST_MESSAGE, MAV.MAV_CMD_SET_MESSAGE_INTERVAL,
            MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, ARM_DISARM, MAV.MAV_CMD_DO_SET_MODE)
BAD = (math.nan, math.inf, -math.inf, 3.4e38)
MISSION_DEADLINE = 120.0


def trajectory(truths: list[WorldTruth]) -> list[tuple[Any, ...]]:
    return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy, t.obstacles) for t in truths]


def hostile_frames() -> list[bytes]:
    """Every answered command with each bad value in every parameter, as COMMAND_LONG and
    COMMAND_INT, from another system and from the planner's own ids; and SET_MESSAGE_
    INTERVAL switching the UGV's pose and heartbeat off."""
    frames = []
    for ids in ((42, 1), (PLANNER_SYSTEM, MAV.MAV_COMP_ID_ONBOARD_COMPUTER)):
        tx = mavlink2.MAVLink(None, srcSystem=ids[0], srcComponent=ids[1])
        for command in COMMANDS:
            for bad in BAD:
                frames.append(tx.command_long_encode(1, 1, command, 0, *[bad] * 7).pack(tx))
                frames.append(tx.command_int_encode(1, 1, 0, command, 0, 0, *[bad] * 4, 0, 0,
                                                    bad).pack(tx))
        for stream in (MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED, MAV.MAVLINK_MSG_ID_HEARTBEAT):
            frames.append(tx.command_long_encode(1, 1, MAV.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                 stream, -1, 0, 0, 0, 0, 0).pack(tx))
    return [bytes(f) for f in frames]


class Attacker(OutsideSession):
    """Sends :func:`hostile_frames` on the command key and to a UDP port, until stopped."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, udp_port: int) -> None:
        self.session, self.keys, self.port = session, keys, udp_port
        self.rounds = 0
        super().__init__()

    def _run(self) -> None:
        frames = hostile_frames()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
            while not self.stop.wait(0.1):
                for frame in frames:
                    self.session.put(self.keys.ugv_command, frame)
                    udp.sendto(frame, ("127.0.0.1", self.port))
                self.rounds += 1


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def test_nan_commands_on_zenoh_and_udp_leave_the_lockstep_trajectory_unchanged(
        cosim: Any, zsession: zenoh.Session) -> None:
    twin = run_episode(PAPER, record=True)
    assert twin.recording is not None
    port = free_udp_port()
    path = cosim.scenario_file(PAPER)
    tap, live = cosim.tap(), cosim.liveliness()
    world = cosim.start("world_sim", "world_sim.process", [
        "--scenario", str(path), "--listen", "tcp/127.0.0.1:0",
        "--wait-for", "uav_observer,ugv_planner,tester",
        "--mavlink-out", f"udpin:127.0.0.1:{port}"])
    observer, planner = cosim.observer(), cosim.planner()
    live.wait_alive(["world_sim", "uav_observer", "ugv_planner"], [world, observer, planner])
    with Attacker(zsession, cosim.keys, port) as attacker:
        tap.wait_for(lambda t: attacker.rounds > 0, "the first attack round")
        cosim.declare_tester()
        code = world.popen.wait(MISSION_DEADLINE)
        rounds = attacker.rounds

    assert code == {"success": 0, "collision": 3}[twin.outcome], world.log()
    assert rounds > 1
    observer.check_running()
    planner.check_running()
    assert trajectory(tap.truths()) == trajectory(twin.recording.truths)
    counts = world.counts()
    assert counts["refused_commands"] >= len(hostile_frames())
    assert counts["lockstep_timeouts"] == 0
    assert "Traceback" not in world.log()
    assert planner.stop() == 0
    assert observer.stop() == 0
