"""The vehicles' answers: every command ACKed, the mode table, who may change modes."""

from __future__ import annotations

import logging
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from protocol.mavlink import MavlinkParser, MavlinkWriter
from protocol.scenario import Scenario
from world_sim.shell.authority import Authority
from world_sim.shell.autopilot import Autopilot, StreamRequest, mode_of, px4_custom_mode

MAV = mavlink2
GCS, OTHER = (245, 190), (250, 1)


class Station:
    """A sender with its own ids, and what the vehicles answered it."""

    def __init__(self, ids: tuple[int, int]) -> None:
        self.tx = mavlink2.MAVLink(None, srcSystem=ids[0], srcComponent=ids[1])
        self.answers: list[tuple[int, Any]] = []
        self.parser = MavlinkParser()

    def reply(self, system: int, build: Any) -> None:
        self.answers += [(system, m) for m in self.parser.parse(build(MavlinkWriter(system, 1)))]

    def msg(self, encoded: Any) -> Any:
        return self.parser.parse(encoded.pack(self.tx))[0]

    def command(self, command: int, *params: float, target: int = 1) -> Any:
        p = (*params, *([0.0] * (7 - len(params))))
        return self.msg(self.tx.command_long_encode(target, 1, command, 0, *p))

    def acks(self) -> list[tuple[int, int]]:
        return [(m.command, m.result) for _, m in self.answers if m.get_type() == "COMMAND_ACK"]


@pytest.fixture
def pilot() -> Autopilot:
    log = logging.getLogger("test")
    return Autopilot(Scenario(), Authority(log), log, {})


def test_every_command_long_is_acked_unsupported_when_not_handled(pilot: Autopilot) -> None:
    gcs = Station(GCS)
    for command in (MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV.MAV_CMD_DO_SET_HOME, 31999):
        pilot.handle(gcs.command(command), gcs.reply)
    assert [r for _, r in gcs.acks()] == [MAV.MAV_RESULT_UNSUPPORTED] * 3


def test_arm_then_offboard_velocity_then_hold_ignores_setpoints(pilot: Autopilot) -> None:
    gcs = Station(GCS)
    pilot.handle(gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), gcs.reply)
    setpoint = gcs.msg(gcs.tx.set_position_target_local_ned_encode(
        100, 1, 1, MAV.MAV_FRAME_LOCAL_NED, 0x09C7, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0))
    assert pilot.handle(setpoint, gcs.reply) is not None
    custom = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    pilot.handle(gcs.command(MAV.MAV_CMD_DO_SET_MODE, custom, 4, 3), gcs.reply)  # PX4 AUTO.LOITER
    assert pilot.holding
    assert pilot.handle(setpoint, gcs.reply) is None
    assert pilot.counts["ignored"] == 1
    assert [r for _, r in gcs.acks()] == [MAV.MAV_RESULT_ACCEPTED] * 2


def test_only_the_commander_may_change_the_mode(pilot: Autopilot) -> None:
    gcs, other = Station(GCS), Station(OTHER)
    pilot.handle(gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), gcs.reply)
    pilot.handle(other.msg(other.tx.set_mode_encode(1, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                    px4_custom_mode("HOLD"))), other.reply)
    assert pilot.mode == "GUIDED"
    assert other.acks() == [(11, MAV.MAV_RESULT_DENIED)]
    assert pilot.authority.forged == 1


@pytest.mark.parametrize(("base", "custom", "sub", "mode"), [
    (MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0, "GUIDED"),        # PX4 OFFBOARD
    (MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 15, 0, "GUIDED"),       # ArduPilot Rover GUIDED
    (MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 0, "HOLD"),          # Rover HOLD / PX4 AUTO
    (MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6 << 16, 0, "GUIDED"),  # PX4 packed custom_mode
    (MAV.MAV_MODE_FLAG_GUIDED_ENABLED, 0, 0, "GUIDED"),
    (MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 11, 0, None),           # RTL: not in the table
    (MAV.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED, 0, 0, None)])
def test_mode_table(base: int, custom: int, sub: int, mode: str | None) -> None:
    assert mode_of(base, custom, sub) == mode


def test_unsupported_mode_is_acked_with_a_statustext(pilot: Autopilot) -> None:
    gcs = Station(GCS)
    pilot.handle(gcs.command(MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 11),
                 gcs.reply)
    assert gcs.acks() == [(MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_RESULT_UNSUPPORTED)]
    assert any(m.get_type() == "STATUSTEXT" for _, m in gcs.answers)


def test_params_and_message_requests_are_answered_by_the_addressed_vehicle(
        pilot: Autopilot) -> None:
    gcs = Station(GCS)
    pilot.handle(gcs.msg(gcs.tx.param_request_list_encode(2, 1)), gcs.reply)
    pilot.handle(gcs.msg(gcs.tx.param_request_list_encode(1, 1)), gcs.reply)
    values = [(system, m.param_id) for system, m in gcs.answers]
    assert values[0] == (2, "SYSID_THISMAV")
    assert [n for s, n in values if s == 1] == ["SYSID_THISMAV", "MAX_SPEED", "SP_TIMEOUT"]
    pilot.handle(gcs.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 500_000), gcs.reply)
    pilot.handle(gcs.command(MAV.MAV_CMD_REQUEST_MESSAGE, 147), gcs.reply)  # BATTERY_STATUS
    assert pilot.requested == [StreamRequest(gcs.reply, 1, 33, 0.5)]
    assert gcs.acks() == [(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAV_RESULT_ACCEPTED),
                          (MAV.MAV_CMD_REQUEST_MESSAGE, MAV.MAV_RESULT_UNSUPPORTED)]
