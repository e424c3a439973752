"""protocol.mavlink: frames to bytes and back, bad frames rejected, wire rounding matched."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from protocol.errors import ProtocolError
from protocol.mavlink import (
    VELOCITY_ONLY,
    Home,
    MavlinkParser,
    MavlinkWriter,
    as_received,
    as_received_command,
    check_link_url,
    command_from,
    state_from,
    tick_of,
    time_boot_ms,
    velocity_command_from,
)
from protocol.messages import VehicleState, VelocityCommand

MAVLINK2_MAGIC = 0xFD
SEQ_OFFSET = 4  # magic, len, incompat_flags, compat_flags, seq
HEADER_LENGTH = 10
CHECKSUM_LENGTH = 2

STATE = VehicleState(3.5, -2.25, -12.0, 0.5, 1.25, -0.125, 0.75)
COMMAND = VelocityCommand(tick=12, t=1.2, vx=1.5, vy=-0.5, vz=0.0)


def _f32(value: float) -> float:
    return float(np.float32(value))


def _writer() -> MavlinkWriter:
    return MavlinkWriter(system=1, component=1)


FRAMES: dict[str, Callable[[MavlinkWriter], bytes]] = {
    "HEARTBEAT": lambda w: w.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER),
    "LOCAL_POSITION_NED": lambda w: w.local_position(STATE, 1.2),
    "ATTITUDE": lambda w: w.attitude(STATE, 1.2),
    "SET_POSITION_TARGET_LOCAL_NED": lambda w: w.velocity_setpoint(COMMAND),
    "POSITION_TARGET_LOCAL_NED": lambda w: w.position_target(COMMAND),
    "COMMAND_LONG": lambda w: w.command_long(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,)),
    "COMMAND_ACK": lambda w: w.command_ack(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM,
                                           mavlink2.MAV_RESULT_ACCEPTED),
}


def _one(frame: bytes) -> Any:
    messages = MavlinkParser().parse(frame)
    assert len(messages) == 1
    return messages[0]


# ------------------------------------------------------------------ building and parsing

@pytest.mark.parametrize("name", list(FRAMES))
def test_every_frame_is_mavlink2_and_parses_back_to_its_type(name: str) -> None:
    frame = FRAMES[name](MavlinkWriter(system=7, component=3))
    assert isinstance(frame, bytes)
    assert frame[0] == MAVLINK2_MAGIC
    msg = _one(frame)
    assert msg.get_type() == name
    assert msg.get_srcSystem() == 7
    assert msg.get_srcComponent() == 3


def test_heartbeat_fields() -> None:
    msg = _one(_writer().heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER, custom_mode=4))
    assert msg.type == mavlink2.MAV_TYPE_GROUND_ROVER
    assert msg.autopilot == mavlink2.MAV_AUTOPILOT_GENERIC
    assert msg.system_status == mavlink2.MAV_STATE_ACTIVE
    assert msg.custom_mode == 4


def test_local_position_fields() -> None:
    msg = _one(_writer().local_position(STATE, 1.2))
    assert msg.time_boot_ms == 1200
    assert (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz) == (
        STATE.x, STATE.y, STATE.z, STATE.vx, STATE.vy, STATE.vz)


def test_attitude_fields() -> None:
    msg = _one(_writer().attitude(STATE, 1.2))
    assert msg.time_boot_ms == 1200
    assert msg.yaw == STATE.yaw
    assert (msg.roll, msg.pitch) == (0.0, 0.0)


@pytest.mark.parametrize("name", ["SET_POSITION_TARGET_LOCAL_NED", "POSITION_TARGET_LOCAL_NED"])
def test_setpoint_frames_carry_velocity_only_in_local_ned(name: str) -> None:
    msg = _one(FRAMES[name](_writer()))
    assert msg.type_mask == VELOCITY_ONLY
    assert msg.coordinate_frame == mavlink2.MAV_FRAME_LOCAL_NED
    assert msg.time_boot_ms == time_boot_ms(COMMAND.t)
    assert (msg.vx, msg.vy, msg.vz) == (COMMAND.vx, COMMAND.vy, COMMAND.vz)


def test_velocity_setpoint_targets_the_given_system() -> None:
    msg = _one(_writer().velocity_setpoint(COMMAND, target_system=4, target_component=2))
    assert (msg.target_system, msg.target_component) == (4, 2)


def test_velocity_only_mask_ignores_position_acceleration_and_yaw() -> None:
    ignore_position = 0b111
    use_velocity = 0b111 << 3
    ignore_acceleration = 0b111 << 6
    ignore_yaw_and_rate = 0b11 << 10
    assert VELOCITY_ONLY & ignore_position == ignore_position
    assert VELOCITY_ONLY & use_velocity == 0
    assert VELOCITY_ONLY & ignore_acceleration == ignore_acceleration
    assert VELOCITY_ONLY & ignore_yaw_and_rate == ignore_yaw_and_rate


def test_command_long_round_trips_through_command_from() -> None:
    msg = _one(_writer().command_long(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 21196.0)))
    command, params = command_from(msg)
    assert command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
    assert params == (1.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_command_long_refuses_more_than_seven_params() -> None:
    with pytest.raises(ProtocolError, match="params"):
        _writer().command_long(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,) * 8)


def test_command_ack_fields() -> None:
    msg = _one(_writer().command_ack(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM,
                                     mavlink2.MAV_RESULT_ACCEPTED, target_system=245))
    assert msg.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
    assert msg.result == mavlink2.MAV_RESULT_ACCEPTED
    assert msg.target_system == 245


# ------------------------------------------------------------------ sequence numbers

def test_sequence_numbers_increment_and_wrap() -> None:
    writer = _writer()
    seqs = [writer.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER)[SEQ_OFFSET] for _ in range(300)]
    assert seqs == [i % 256 for i in range(300)]


def test_sequence_numbers_count_across_frame_types() -> None:
    writer = _writer()
    parsed = MavlinkParser().parse(b"".join(build(writer) for build in FRAMES.values()))
    assert [m.get_seq() for m in parsed] == list(range(len(FRAMES)))


def test_each_writer_counts_its_own_sequence() -> None:
    a, b = _writer(), _writer()
    a.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER)
    a.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER)
    assert b.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER)[SEQ_OFFSET] == 0
    assert a.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER)[SEQ_OFFSET] == 2


def test_several_frames_in_one_payload_parse_in_order() -> None:
    writer = _writer()
    payload = b"".join(build(writer) for build in FRAMES.values())
    assert [m.get_type() for m in MavlinkParser().parse(payload)] == list(FRAMES)


# ------------------------------------------------------------------ bad frames

def _flipped(frame: bytes, index: int) -> bytes:
    changed = bytearray(frame)
    changed[index] ^= 0xFF
    return bytes(changed)


@pytest.mark.parametrize("name", list(FRAMES))
@pytest.mark.parametrize("where", ["payload", "checksum-low", "checksum-high"])
def test_bad_crc_is_rejected(name: str, where: str) -> None:
    frame = FRAMES[name](_writer())
    index = {"payload": HEADER_LENGTH, "checksum-low": len(frame) - 2,
             "checksum-high": len(frame) - 1}[where]
    with pytest.raises(ProtocolError):
        MavlinkParser().parse(_flipped(frame, index))


@pytest.mark.parametrize("payload", [
    b"hello world",
    b"\x00" * 16,
    b"\xfd",
    b"\xfd\x09\x00\x00\x00\x01\x01\x00\x00\x00" + b"\x00" * 11,   # header ok, CRC wrong
], ids=["text", "zeros", "magic-only", "zero-crc"])
def test_garbage_is_rejected(payload: bytes) -> None:
    with pytest.raises(ProtocolError):
        MavlinkParser().parse(payload)


@pytest.mark.parametrize("msgid", [b"\xff\xff\xff", b"\x39\x30\x00"], ids=["16777215", "12345"])
def test_frame_with_an_unknown_message_id_is_rejected(msgid: bytes) -> None:
    """MavlinkParser.parse rejects pymavlink's MAVLink_unknown messages.

    pymavlink cannot check the CRC of a message id it has no CRC_EXTRA for, so it returns
    an ``UNKNOWN_<id>`` message: 12 arbitrary bytes that start with 0xFD pass as a frame.
    """
    garbage = b"\xfd\x00\x00\x00\x00\x01\x01" + msgid + b"\x00\x00"
    with pytest.raises(ProtocolError):
        MavlinkParser().parse(garbage)


@pytest.mark.parametrize("name", list(FRAMES))
def test_every_truncation_of_a_frame_is_rejected(name: str) -> None:
    frame = FRAMES[name](_writer())
    for length in range(1, len(frame)):
        with pytest.raises(ProtocolError):
            MavlinkParser().parse(frame[:length])


@pytest.mark.parametrize("empty", [b"", bytearray(), memoryview(b"")],
                         ids=["bytes", "bytearray", "memoryview"])
def test_empty_payload_is_rejected(empty: Any) -> None:
    with pytest.raises(ProtocolError, match="empty"):
        MavlinkParser().parse(empty)


def test_good_frame_followed_by_garbage_rejects_the_whole_payload() -> None:
    frame = FRAMES["HEARTBEAT"](_writer())
    parser = MavlinkParser()
    with pytest.raises(ProtocolError):
        parser.parse(frame + b"junk")
    with pytest.raises(ProtocolError):
        parser.parse(frame + frame[:5])


BAD_PAYLOADS = {
    "crc": _flipped(FRAMES["LOCAL_POSITION_NED"](_writer()), HEADER_LENGTH),
    "garbage": b"not mavlink at all",
    "truncated": FRAMES["LOCAL_POSITION_NED"](_writer())[:-3],
    "empty": b"",
    "frame+partial": FRAMES["HEARTBEAT"](_writer()) + FRAMES["ATTITUDE"](_writer())[:8],
}


@pytest.mark.parametrize("bad", list(BAD_PAYLOADS))
def test_parser_recovers_after_an_error(bad: str) -> None:
    parser = MavlinkParser()
    good = _writer().local_position(STATE, 2.0)
    with pytest.raises(ProtocolError):
        parser.parse(BAD_PAYLOADS[bad])
    messages = parser.parse(good)
    assert [m.get_type() for m in messages] == ["LOCAL_POSITION_NED"]
    assert messages[0].time_boot_ms == 2000


def test_one_parser_parses_many_payloads() -> None:
    parser, writer = MavlinkParser(), _writer()
    for i in range(5):
        (msg,) = parser.parse(writer.attitude(STATE, i * 0.1))
        assert msg.time_boot_ms == i * 100


@given(st.binary(max_size=120))
def test_random_bytes_parse_or_raise_protocol_error(payload: bytes) -> None:
    try:
        messages = MavlinkParser().parse(payload)
    except ProtocolError:
        return
    assert messages
    assert all(m.get_type() != "BAD_DATA" for m in messages)


@given(st.sampled_from(list(FRAMES)), st.data())
def test_corrupted_frames_parse_or_raise_protocol_error(name: str, data: Any) -> None:
    frame = bytearray(FRAMES[name](_writer()))
    index = data.draw(st.integers(min_value=0, max_value=len(frame) - 1))
    frame[index] = data.draw(st.integers(min_value=0, max_value=255).filter(
        lambda b: b != frame[index]))
    try:
        messages = MavlinkParser().parse(bytes(frame))
    except ProtocolError:
        return
    assert all(m.get_type() != "BAD_DATA" for m in messages)


# ------------------------------------------------------------------ wire rounding

position = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)
speed = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)
yaw = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)
states = st.builds(VehicleState, x=position, y=position, z=position, vx=speed, vy=speed,
                   vz=speed, yaw=yaw)
ticks = st.integers(min_value=0, max_value=10**6)
dts = st.sampled_from([0.1, 0.05])


@given(states, ticks, dts)
def test_as_received_equals_the_parse_of_position_and_attitude(
        state: VehicleState, tick: int, dt: float) -> None:
    writer = _writer()
    position_msg, attitude_msg = MavlinkParser().parse(
        writer.local_position(state, tick * dt) + writer.attitude(state, tick * dt))
    assert state_from(position_msg, attitude_msg) == as_received(state)
    assert position_msg.time_boot_ms == attitude_msg.time_boot_ms == time_boot_ms(tick * dt)


@given(states)
def test_as_received_rounds_to_float32(state: VehicleState) -> None:
    received = as_received(state)
    assert received.x == _f32(state.x)
    assert received.yaw == _f32(state.yaw)
    assert as_received(received) == received


def test_state_from_without_attitude_has_zero_yaw() -> None:
    msg = _one(_writer().local_position(STATE, 0.0))
    assert state_from(msg) == VehicleState(STATE.x, STATE.y, STATE.z, STATE.vx, STATE.vy,
                                           STATE.vz, yaw=0.0)


@given(ticks, dts, speed, speed)
def test_as_received_command_velocities_and_tick_equal_the_wire(
        tick: int, dt: float, vx: float, vy: float) -> None:
    cmd = VelocityCommand(tick=tick, t=tick * dt, vx=vx, vy=vy)
    wire = velocity_command_from(_one(_writer().velocity_setpoint(cmd)), dt)
    local = as_received_command(cmd)
    assert (wire.tick, wire.vx, wire.vy, wire.vz) == (local.tick, local.vx, local.vy, local.vz)


@given(ticks, dts, speed, speed)
def test_as_received_command_equals_the_parse_of_velocity_setpoint(
        tick: int, dt: float, vx: float, vy: float) -> None:
    """as_received_command rounds ``t`` as the wire does (time_boot_ms / 1000).

    Example: tick 3 at dt 0.1 has t = 0.30000000000000004 locally but 0.3 after the wire;
    without the rounding an in-process run would not see exactly what the processes see.
    """
    cmd = VelocityCommand(tick=tick, t=tick * dt, vx=vx, vy=vy)
    wire = velocity_command_from(_one(_writer().velocity_setpoint(cmd)), dt)
    assert as_received_command(cmd) == wire


# ------------------------------------------------------------------ rejecting setpoints

def _raw_setpoint(type_mask: int = VELOCITY_ONLY,
                  frame: int = mavlink2.MAV_FRAME_LOCAL_NED, vx: float = 1.0) -> Any:
    mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=1)
    packed = mav.set_position_target_local_ned_encode(
        100, 1, 1, frame, type_mask, 0.0, 0.0, 0.0, vx, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0).pack(mav)
    return _one(packed)


def test_raw_velocity_setpoint_is_accepted() -> None:
    cmd = velocity_command_from(_raw_setpoint(), 0.1)
    assert (cmd.tick, cmd.t, cmd.vx, cmd.vy, cmd.vz) == (1, 0.1, 1.0, 0.0, 0.0)


@pytest.mark.parametrize("mask", [0b110111111000, 0b110000000000, 0, 0b111111111111,
                                  0b110000111111, 0b110111000000, 0b110111010111])
def test_velocity_command_from_rejects_a_non_velocity_type_mask(mask: int) -> None:
    """Position-only, acceleration-only, position+velocity and no-velocity masks."""
    with pytest.raises(ProtocolError, match="type_mask"):
        velocity_command_from(_raw_setpoint(type_mask=mask), 0.1)


@pytest.mark.parametrize("mask", [VELOCITY_ONLY, 0x09C7, 0x05C7, 0x01C7, 0x0FC7, 0x0DE7])
def test_velocity_command_from_takes_any_velocity_mask_whatever_its_yaw_bits(mask: int) -> None:
    """MAVSDK's set_velocity_ned sends 0x09C7 (yaw used); 0x0DE7 ignores vz (taken as 0)."""
    cmd = velocity_command_from(_raw_setpoint(type_mask=mask), 0.1)
    assert (cmd.vx, cmd.vz) == (1.0, 0.0)


def test_global_int_velocity_setpoint_is_accepted() -> None:
    msg = _one(mavlink2.MAVLink(None).set_position_target_global_int_encode(
        200, 1, 1, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0x09C7, 0, 0, 0.0, 0.5, -0.25,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(mavlink2.MAVLink(None)))
    cmd = velocity_command_from(msg, 0.1)
    assert (cmd.tick, cmd.vx, cmd.vy) == (2, 0.5, -0.25)


@pytest.mark.parametrize(("url", "reason"), [
    ("udpot:127.0.0.1:14550", "unknown MAVLink link scheme"),
    ("udpout:127.0.0.1:70000", "port in 1-65535"), ("udpin:127.0.0.1:0", "port in 1-65535"),
    ("tcp:localhost", "port in 1-65535"), ("14550", "unknown MAVLink link scheme")])
def test_check_link_url_rejects_bad_urls_in_one_line(url: str, reason: str) -> None:
    with pytest.raises(ProtocolError, match=reason) as info:
        check_link_url(url)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("url", ["udpout:127.0.0.1:14550", "udpin:0.0.0.0:14540",
                                 "tcpin:127.0.0.1:5760", "tcp:[::1]:5760", "/dev/ttyACM0,57600"])
def test_check_link_url_accepts_what_pymavlink_opens(url: str) -> None:
    assert check_link_url(url) == url


def test_home_to_global_is_flat_earth_north_east_up() -> None:
    home = Home(47.0, 8.0, 500.0)
    lat, lon, alt = home.to_global(111.32, 0.0, -10.0)
    assert lat == pytest.approx(47.001e7, abs=2e2)
    assert (lon, alt) == (80_000_000, 510_000)
    _, lon_east, _ = home.to_global(0.0, 100.0, 0.0)
    assert lon_east > 80_000_000


@pytest.mark.parametrize("frame", [mavlink2.MAV_FRAME_BODY_NED, mavlink2.MAV_FRAME_LOCAL_OFFSET_NED,
                                   mavlink2.MAV_FRAME_GLOBAL])
def test_velocity_command_from_rejects_a_non_local_ned_frame(frame: int) -> None:
    with pytest.raises(ProtocolError, match="coordinate_frame"):
        velocity_command_from(_raw_setpoint(frame=frame), 0.1)


@pytest.mark.parametrize("vx", [math.nan, math.inf, -math.inf])
def test_velocity_command_from_rejects_a_non_finite_velocity(vx: float) -> None:
    with pytest.raises(ProtocolError, match="finite"):
        velocity_command_from(_raw_setpoint(vx=vx), 0.1)


@pytest.mark.parametrize("name", ["HEARTBEAT", "POSITION_TARGET_LOCAL_NED", "COMMAND_LONG"])
def test_velocity_command_from_rejects_other_messages(name: str) -> None:
    with pytest.raises(ProtocolError, match="SET_POSITION_TARGET_LOCAL_NED"):
        velocity_command_from(_one(FRAMES[name](_writer())), 0.1)


@pytest.mark.parametrize("name", ["ATTITUDE", "HEARTBEAT"])
def test_state_from_rejects_other_messages(name: str) -> None:
    with pytest.raises(ProtocolError, match="LOCAL_POSITION_NED"):
        state_from(_one(FRAMES[name](_writer())))


def test_state_from_rejects_a_non_finite_position() -> None:
    bad = VehicleState(math.nan, 0.0)
    with pytest.raises(ProtocolError, match="finite"):
        state_from(_one(_writer().local_position(bad, 0.0)))


def test_command_from_rejects_other_messages() -> None:
    with pytest.raises(ProtocolError, match="COMMAND_LONG"):
        command_from(_one(FRAMES["COMMAND_ACK"](_writer())))


# ------------------------------------------------------------------ time stamps

@pytest.mark.parametrize("dt", [0.1, 0.05])
def test_tick_round_trips_through_time_boot_ms_up_to_a_million(dt: float) -> None:
    wrong = [k for k in range(10**6 + 1) if tick_of(time_boot_ms(k * dt), dt) != k]
    assert wrong == []


@given(ticks, dts)
def test_tick_survives_the_setpoint_wire(tick: int, dt: float) -> None:
    cmd = VelocityCommand(tick=tick, t=tick * dt, vx=0.5, vy=0.5)
    assert velocity_command_from(_one(_writer().velocity_setpoint(cmd)), dt).tick == tick


@pytest.mark.parametrize(("t", "ms"), [(0.0, 0), (0.1, 100), (1.2344, 1234), (1.2346, 1235),
                                       (100_000.0, 100_000_000)])
def test_time_boot_ms_rounds_to_the_millisecond(t: float, ms: int) -> None:
    assert time_boot_ms(t) == ms


def test_time_boot_ms_fits_uint32() -> None:
    assert time_boot_ms(2**32 / 1000.0) == 0
    assert 0 <= time_boot_ms(5_000_000.0) < 2**32


_EDGES = [0.0, -0.0, math.inf, -math.inf, math.nan, 1e-46, -7e-46, 1.401298464324817e-45,
          3.4028235e38, 0.1, -1234.5678]


def _bits(values: Any) -> list[bytes]:
    return [np.float64(v).tobytes() for v in values]


@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64,
                                    min_value=None, max_value=None).filter(
                              lambda v: math.isnan(v) or abs(v) < 3.4e38),
                          st.sampled_from(_EDGES)), min_size=7, max_size=7))
def test_as_received_rounds_as_numpy_float32_does(values: list[float]) -> None:
    """All seven fields packed at once give each field numpy's float32 bits."""
    got = as_received(VehicleState(*values))
    want = [float(np.float32(v)) for v in values]
    assert _bits([got.x, got.y, got.z, got.vx, got.vy, got.vz, got.yaw]) == _bits(want)


def test_as_received_beyond_float32_takes_numpys_conversion() -> None:
    with np.errstate(over="ignore"):
        got = as_received(VehicleState(1e300, -1e300, 1.0))
        command = as_received_command(VelocityCommand(3, 0.3, 1e300, 0.25, -0.1))
    assert (got.x, got.y, got.z) == (math.inf, -math.inf, 1.0)
    assert (command.vx, command.vy, command.vz) == (math.inf, 0.25, float(np.float32(-0.1)))
