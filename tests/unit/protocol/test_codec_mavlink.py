"""The fixed-layout MAVLink route gives pymavlink's frames and messages, bit for bit."""

from __future__ import annotations

import os
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from protocol.codec_mavlink import layout, unpack_frames, x25crc
from protocol.errors import ProtocolError
from protocol.mavlink import MavlinkParser, MavlinkWriter, time_boot_ms
from protocol.messages import VehicleState, VelocityCommand
from protocol.signing import SignatureCheck, Signing

KEY = bytes(range(32))
finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, width=32)
ATTRIBUTES = ("_type", "_fieldnames", "_crc", "_signed", "_link_id", "_instance_field",
              "_instance_offset", "_instances")


def reference(system: int, component: int, signing: Signing | None, timestamp: int) -> Any:
    """A pymavlink MAVLink object in the state MavlinkWriter keeps."""
    mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
    if signing is not None:
        mav.signing.secret_key, mav.signing.link_id = signing.key, signing.link_id
        mav.signing.sign_outgoing, mav.signing.timestamp = True, timestamp
    return mav


def slow_parse(payload: bytes) -> list[Any]:
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    return mav.parse_buffer(payload) or []


def same_message(a: Any, b: Any) -> None:
    assert type(a) is type(b)
    assert a == b  # pymavlink's equality: type, CRC, seq, ids, every field
    assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
    assert bytes(a.get_payload()) == bytes(b.get_payload())
    assert vars(a.get_header()) == vars(b.get_header())
    for name in ATTRIBUTES:
        assert getattr(a, name) == getattr(b, name), name
    for name in a.get_fieldnames():
        assert repr(getattr(a, name)) == repr(getattr(b, name)), name
    assert type(a.get_msgbuf()) is type(b.get_msgbuf())


def test_crc_is_pymavlink_x25() -> None:
    slow = mavlink2._x25crc_slow
    for n in (0, 1, 2, 13, 64, 255):
        data = os.urandom(n)
        assert x25crc(data) == slow(data).crc


@settings(max_examples=60, deadline=None)
@given(st.tuples(*[finite] * 7), st.floats(0, 4e6), st.integers(0, 255),
       st.booleans(), st.integers(0, 2 ** 40))
def test_hot_frames_are_pymavlink_frames(values: tuple[float, ...], t: float, seq: int,
                                         signed: bool, timestamp: int) -> None:
    signing = Signing(KEY, link_id=3) if signed else None
    state, cmd = VehicleState(*values), VelocityCommand(1, t, *values[:3])
    writer = MavlinkWriter(2, 1, signing, timestamp)
    writer._mav.seq = seq
    mav = reference(2, 1, signing, timestamp)
    ms = time_boot_ms(t)
    expected = [
        mav.local_position_ned_encode(ms, *values[:6]),
        mav.attitude_encode(ms, 0.0, 0.0, values[6], 0.0, 0.0, 0.0),
        mav.set_position_target_local_ned_encode(
            ms, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, 0b110111000111, 0.0, 0.0, 0.0,
            *values[:3], 0.0, 0.0, 0.0, 0.0, 0.0),
        mav.position_target_local_ned_encode(
            ms, mavlink2.MAV_FRAME_LOCAL_NED, 0b110111000111, 0.0, 0.0, 0.0, *values[:3],
            0.0, 0.0, 0.0, 0.0, 0.0)]
    got = [writer.local_position(state, t), writer.attitude(state, t),
           writer.velocity_setpoint(cmd), writer.position_target(cmd)]
    for i, (frame, msg) in enumerate(zip(got, expected, strict=True)):
        mav.seq = (seq + i) % 256
        assert frame == msg.pack(mav)
    assert writer._mav.signing.timestamp == mav.signing.timestamp
    payload = b"".join(got)
    fast = MavlinkParser().parse(payload)
    assert len(fast) == 4
    for a, b in zip(fast, slow_parse(payload), strict=True):
        same_message(a, b)


def test_signed_fast_frames_pass_the_signature_check_and_replays_do_not() -> None:
    writer = MavlinkWriter(245, 191, Signing(KEY, 1), timestamp=1000)
    check = SignatureCheck(KEY)
    frame = writer.velocity_setpoint(VelocityCommand(3, 0.3, 1.0, -2.0))
    (msg,) = MavlinkParser().parse(frame)
    assert check.refusal(msg, 1000) is None
    assert check.refusal(MavlinkParser().parse(frame)[0], 1000).kind == "replayed"
    forged = MavlinkWriter(245, 191, Signing(bytes(32), 1), timestamp=5000)
    (bad,) = MavlinkParser().parse(forged.velocity_setpoint(VelocityCommand(4, 0.4, 1.0, 0.0)))
    assert check.refusal(bad, 1000).kind == "bad_signature"


def test_all_zero_payload_keeps_one_byte_as_pymavlink() -> None:
    writer, mav = MavlinkWriter(1, 1), reference(1, 1, None, 0)
    state = VehicleState(0.0, 0.0)
    assert writer.attitude(state, 0.0) == mav.attitude_encode(0, 0, 0, 0, 0, 0, 0).pack(mav)


@pytest.mark.parametrize("damage", ["crc", "truncated", "v1", "garbage", "flags"])
def test_what_the_fast_route_declines_pymavlink_still_rejects(damage: str) -> None:
    frame = bytearray(MavlinkWriter(2, 1).local_position(VehicleState(1.0, 2.0), 0.1))
    if damage == "crc":
        frame[-1] ^= 0xFF
    elif damage == "truncated":
        frame = frame[:-3]
    elif damage == "v1":
        frame[0] = 0xFE
    elif damage == "garbage":
        frame = bytearray(b"\x00\x01") + frame
    else:
        frame[2] = 0x04
    assert unpack_frames(bytes(frame)) is None
    with pytest.raises(ProtocolError, match="mavlink: "):
        MavlinkParser().parse(bytes(frame))


def test_messages_with_arrays_or_strings_take_pymavlink() -> None:
    assert layout(mavlink2.MAVLINK_MSG_ID_STATUSTEXT) is None
    assert layout(mavlink2.MAVLINK_MSG_ID_HOME_POSITION) is None  # q[4]
    frame = MavlinkWriter(1, 1).statustext("hello")
    assert unpack_frames(frame) is None
    assert MavlinkParser().parse(frame)[0].text == "hello"


def test_other_simple_messages_decode_as_pymavlink() -> None:
    writer = MavlinkWriter(1, 1)
    payload = writer.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER) + writer.command_long(400, (1.0,))
    fast = unpack_frames(payload)
    assert fast is not None
    for a, b in zip(fast, slow_parse(payload), strict=True):
        same_message(a, b)
