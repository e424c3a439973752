"""Hostile commands: any float in any parameter of every command, and stream requests.

A COMMAND_LONG or COMMAND_INT with NaN, an infinity, a subnormal or 1e38 in a parameter
must get one COMMAND_ACK and change nothing it should not; a stream request applies to
the link it came on and cannot starve what a planner needs.
"""

from __future__ import annotations

import logging
import math
import socket
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from protocol.mavlink import ARM_DISARM, MavlinkParser, MavlinkWriter
from protocol.messages import VehicleState, WorldTruth
from protocol.scenario import Scenario
from world_sim.shell.authority import Authority
from world_sim.shell.autopilot import ANSWERED, Autopilot
from world_sim.shell.mavlink_out import DEFAULT_HOME, MavlinkOut

MAV = mavlink2
COMMANDS = sorted({*ANSWERED, ARM_DISARM, MAV.MAV_CMD_DO_SET_MODE,
                   MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH})
"""Every command the autopilot acts on, and one it only answers UNSUPPORTED."""
FLOATS = st.floats(width=32, allow_nan=True, allow_infinity=True, allow_subnormal=True) | (
    st.sampled_from([math.nan, math.inf, -math.inf, 1e-45, 3.4e38, -3.4e38, 0.5, -1.0]))
USED = {MAV.MAV_CMD_REQUEST_MESSAGE: (0,), MAV.MAV_CMD_SET_MESSAGE_INTERVAL: (0, 1),
        ARM_DISARM: (0,), MAV.MAV_CMD_DO_SET_MODE: (0, 1, 2)}
"""The parameters (0-based) each command reads."""
SOURCE = (245, 190)


def _command(tx: Any, kind: str, command: int, target: int, p: list[float]) -> bytes:
    if kind == "COMMAND_LONG":
        return bytes(tx.command_long_encode(target, 1, command, 0, *p).pack(tx))
    return bytes(tx.command_int_encode(target, 1, MAV.MAV_FRAME_GLOBAL, command, 0, 0,
                                       *p[:4], 0, 0, p[6]).pack(tx))


@settings(max_examples=400, deadline=None, database=None)
@given(kind=st.sampled_from(["COMMAND_LONG", "COMMAND_INT"]), command=st.sampled_from(COMMANDS),
       target=st.sampled_from([0, 1, 2]), params=st.lists(FLOATS, min_size=7, max_size=7),
       armed_first=st.booleans())
def test_any_float_in_any_parameter_gets_one_ack_and_no_crash(
        kind: str, command: int, target: int, params: list[float], armed_first: bool) -> None:
    log = logging.getLogger("test.hostile")
    pilot = Autopilot(Scenario(), Authority(log), log, {})
    tx = mavlink2.MAVLink(None, srcSystem=SOURCE[0], srcComponent=SOURCE[1])
    parser, answers = MavlinkParser(), []

    def reply(system: int, build: Any) -> None:
        answers.extend(parser.parse(build(MavlinkWriter(system, 1))))

    if armed_first:
        arm = _command(tx, "COMMAND_LONG", ARM_DISARM, 1, [1.0] + [0.0] * 6)
        pilot.handle(parser.parse(arm)[0], reply)
    before, answers[:] = (pilot.armed, pilot.mode, list(pilot.requested)), []
    msg = parser.parse(_command(tx, kind, command, target, params))[0]
    assert pilot.handle(msg, reply) is None
    acks = [m for m in answers if m.get_type() == "COMMAND_ACK"]
    assert [a.command for a in acks] == [command]
    used = [msg.param1, msg.param2, msg.param3][:max(USED.get(command, (-1,))) + 1]
    if not all(math.isfinite(v) for v in used):
        assert acks[0].result in (MAV.MAV_RESULT_DENIED, MAV.MAV_RESULT_UNSUPPORTED)
        assert (pilot.armed, pilot.mode, pilot.requested) == before
    if acks[0].result == MAV.MAV_RESULT_DENIED and pilot.counts["refused_commands"]:
        assert pilot.counts["refused_commands"] == 1


def test_the_nan_request_message_of_the_report_is_denied_and_counted() -> None:
    log = logging.getLogger("test.hostile")
    pilot = Autopilot(Scenario(), Authority(log), log, {})
    tx, parser, answers = mavlink2.MAVLink(None, 42, 1), MavlinkParser(), []
    frame = _command(tx, "COMMAND_LONG", MAV.MAV_CMD_REQUEST_MESSAGE, 1, [math.nan] + [0.0] * 6)
    assert len(frame) == 44
    pilot.handle(parser.parse(frame)[0],
                 lambda s, b: answers.extend(parser.parse(b(MavlinkWriter(s, 1)))))
    assert [(a.command, a.result) for a in answers] == [(MAV.MAV_CMD_REQUEST_MESSAGE,
                                                         MAV.MAV_RESULT_DENIED)]
    assert pilot.counts["refused_commands"] == 1


def test_refusals_are_logged_once_per_second_and_all_counted(
        caplog: pytest.LogCaptureFixture) -> None:
    log = logging.getLogger("test.hostile")
    pilot = Autopilot(Scenario(), Authority(log), log, {})
    tx, parser = mavlink2.MAVLink(None, 42, 1), MavlinkParser()
    msg = parser.parse(_command(tx, "COMMAND_LONG", MAV.MAV_CMD_DO_SET_MODE, 1,
                                [math.inf] * 7))[0]
    with caplog.at_level(logging.WARNING):
        for _ in range(500):
            pilot.handle(msg, lambda s, b: None)
    assert pilot.counts["refused_commands"] == 500
    lines = [r.getMessage() for r in caplog.records if "refused commands" in r.getMessage()]
    assert 1 <= len(lines) < 10
    assert "param1: inf is not finite" in lines[0]


def _udp_link() -> tuple[str, socket.socket]:
    """A udpin URL on a free port and a client socket that talks to it."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.settimeout(5.0)
    client.connect(("127.0.0.1", port))
    return f"udpin:127.0.0.1:{port}", client


def _received(client: socket.socket, parser: MavlinkParser) -> list[Any]:
    client.setblocking(False)
    out = []
    try:
        while True:
            out += parser.parse(client.recv(4096))
    except BlockingIOError:
        pass
    client.settimeout(5.0)
    return out


def test_stream_requests_apply_to_their_own_link_and_cannot_starve_the_pose() -> None:
    log = logging.getLogger("test.hostile")
    scenario = Scenario()
    pilot = Autopilot(scenario, Authority(log), log, {})
    (url_a, a), (url_b, b) = _udp_link(), _udp_link()
    links = MavlinkOut([url_a, url_b], DEFAULT_HOME, scenario.map.dt, log)
    try:
        gcs = MavlinkWriter(42, 1)
        off = float(-1)
        a.send(gcs.command_long(MAV.MAV_CMD_SET_MESSAGE_INTERVAL,
                                (MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED, off)))
        a.send(gcs.command_long(MAV.MAV_CMD_SET_MESSAGE_INTERVAL,
                                (MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, off)))
        b.send(MavlinkWriter(43, 1).heartbeat(MAV.MAV_TYPE_GCS))
        got: list[Any] = []
        while len(got) < 3:
            got += list(links.receive())
        for msg, reply in got:
            pilot.handle(msg, reply)
        pa, pb = MavlinkParser(), MavlinkParser()
        acks = [(m.command, m.result) for m in _received_wait(a, pa)
                if m.get_type() == "COMMAND_ACK"]
        assert acks == [(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAV_RESULT_DENIED),
                        (MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAV_RESULT_ACCEPTED)]
        for tick in range(3):
            links.publish(WorldTruth(tick, tick * scenario.map.dt, 0, (), VehicleState(1.0, 2.0),
                                     VehicleState(3.0, 4.0)), pilot)
        on_a = [m.get_type() for m in _received_wait(a, pa) if m.get_srcSystem() == 1]
        on_b = [m.get_type() for m in _received_wait(b, pb) if m.get_srcSystem() == 1]
    finally:
        links.close()
        a.close()
        b.close()
    assert on_a.count("LOCAL_POSITION_NED") == on_b.count("LOCAL_POSITION_NED") == 3
    assert on_a.count("GLOBAL_POSITION_INT") == 0
    assert on_b.count("GLOBAL_POSITION_INT") == 3


def _received_wait(client: socket.socket, parser: MavlinkParser) -> list[Any]:
    """What arrived on ``client``: the first datagram waited for, then what is queued."""
    first = parser.parse(client.recv(4096))
    return first + _received(client, parser)
