"""MAVLink 2 signing: what the writer signs, what the check accepts, and the key file."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from protocol.mavlink import PLANNER_SYSTEM, MavlinkParser, MavlinkWriter
from protocol.messages import VelocityCommand
from protocol.shell.signing_key import new_key_file, read_key
from protocol.signing import (
    KEY_BYTES,
    NEW_STREAM_SLACK,
    SignatureCheck,
    Signing,
    signing_timestamp,
)

KEY = bytes(range(KEY_BYTES))
OTHER = bytes(reversed(range(KEY_BYTES)))
NOW = signing_timestamp(1.8e9)
COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER


def setpoint(writer: MavlinkWriter, tick: int = 3) -> bytes:
    return writer.velocity_setpoint(VelocityCommand(tick, tick * 0.1, 1.0, 0.5))


def parsed(frame: bytes) -> object:
    (msg,) = MavlinkParser().parse(frame)
    return msg


def signer(key: bytes = KEY, stamp: int = NOW, link_id: int = 0) -> MavlinkWriter:
    return MavlinkWriter(PLANNER_SYSTEM, COMPONENT, Signing(key, link_id), stamp)


def test_a_signed_frame_is_accepted_and_carries_the_same_fields() -> None:
    plain, signed = setpoint(MavlinkWriter(PLANNER_SYSTEM, COMPONENT)), setpoint(signer())

    assert len(signed) == len(plain) + 13  # the signature block
    assert SignatureCheck(KEY).refusal(parsed(signed), NOW) is None
    fields = ("time_boot_ms", "vx", "vy", "vz", "type_mask", "target_system")
    got, want = parsed(signed), parsed(plain)
    assert [getattr(got, f) for f in fields] == [getattr(want, f) for f in fields]


def test_pymavlink_accepts_what_the_writer_signs() -> None:
    """Interoperability: a stock pymavlink receiver holding the key verifies the frame."""
    rx = mavlink2.MAVLink(None)
    rx.signing.secret_key = KEY
    rx.signing.timestamp = NOW
    (msg,) = rx.parse_buffer(setpoint(signer()))
    assert msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert rx.signing.goodsig_count == 1


def test_frames_signed_by_pymavlink_are_accepted() -> None:
    tx = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    tx.signing.secret_key, tx.signing.sign_outgoing, tx.signing.timestamp = KEY, True, NOW
    frame = tx.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(tx)
    assert SignatureCheck(KEY).refusal(parsed(frame), NOW) is None


def test_unsigned_and_wrongly_signed_frames_are_refused() -> None:
    check = SignatureCheck(KEY)
    unsigned = check.refusal(parsed(setpoint(MavlinkWriter(PLANNER_SYSTEM, COMPONENT))), NOW)
    wrong = check.refusal(parsed(setpoint(signer(OTHER))), NOW)

    assert unsigned is not None
    assert unsigned.kind == "unsigned"
    assert f"system {PLANNER_SYSTEM} component {COMPONENT}" in unsigned.why
    assert wrong is not None
    assert wrong.kind == "bad_signature"


def test_a_flipped_signature_byte_is_a_bad_signature() -> None:
    frame = bytearray(setpoint(signer()))
    frame[-1] ^= 0x01  # the CRC covers header and payload, not the signature
    refusal = SignatureCheck(KEY).refusal(parsed(bytes(frame)), NOW)
    assert refusal is not None
    assert refusal.kind == "bad_signature"


def test_a_replayed_signed_frame_is_refused() -> None:
    writer, check = signer(), SignatureCheck(KEY)
    first, second = setpoint(writer, 3), setpoint(writer, 4)

    assert check.refusal(parsed(first), NOW) is None
    assert check.refusal(parsed(second), NOW) is None
    again = check.refusal(parsed(first), NOW)
    assert again is not None
    assert again.kind == "replayed"
    later = check.refusal(parsed(second), NOW)
    assert later is not None
    assert later.kind == "replayed"
    assert check.refusal(parsed(setpoint(writer, 5)), NOW) is None  # the sender goes on


def test_streams_are_told_apart_by_link_id() -> None:
    check = SignatureCheck(KEY)
    assert check.refusal(parsed(setpoint(signer(stamp=NOW + 50, link_id=1))), NOW) is None
    assert check.refusal(parsed(setpoint(signer(stamp=NOW, link_id=2))), NOW) is None


def test_a_recording_played_to_a_fresh_receiver_is_refused() -> None:
    old = setpoint(signer(stamp=NOW - NEW_STREAM_SLACK - 1))
    refusal = SignatureCheck(KEY).refusal(parsed(old), NOW)
    assert refusal is not None
    assert refusal.kind == "replayed"
    assert SignatureCheck(KEY).refusal(parsed(setpoint(signer(stamp=NOW - 100))), NOW) is None


def test_a_forged_far_future_timestamp_does_not_lock_out_the_signer() -> None:
    """pymavlink's check_signature stores the timestamp before it compares the digest:
    one forged frame stamped in the far future makes the genuine stream look replayed."""
    forged = setpoint(signer(OTHER, stamp=(1 << 48) - 10))
    genuine = setpoint(signer())
    check = SignatureCheck(KEY)
    assert check.refusal(parsed(forged), NOW) is not None
    assert check.refusal(parsed(genuine), NOW) is None

    rx = mavlink2.MAVLink(None)  # the behaviour this check avoids
    rx.signing.secret_key, rx.signing.timestamp = KEY, NOW
    assert not rx.check_signature(bytearray(forged), PLANNER_SYSTEM, COMPONENT)
    assert not rx.check_signature(bytearray(genuine), PLANNER_SYSTEM, COMPONENT)


@pytest.mark.parametrize(("key", "link_id"), [(b"short", 0), (KEY + b"x", 0), (KEY, 256)])
def test_bad_signing_parameters_are_refused(key: bytes, link_id: int) -> None:
    with pytest.raises(ValueError, match="signing"):
        Signing(key, link_id)


def test_a_new_key_file_is_private_and_reads_back(tmp_path: Path) -> None:
    path = new_key_file(tmp_path / "k")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    key = read_key(str(path))
    assert len(key) == KEY_BYTES
    assert read_key(str(new_key_file(tmp_path / "j"))) != key  # fresh per run


def test_a_raw_key_file_is_read(tmp_path: Path) -> None:
    path = tmp_path / "raw"
    path.write_bytes(KEY)
    path.chmod(0o600)
    assert read_key(str(path)) == KEY


@pytest.mark.parametrize(("content", "mode", "words"), [
    (KEY.hex(), 0o644, "lets others read"),
    ("abcd", 0o600, "expected 32 bytes or 64 hex digits"),
    ("zz" * 32, 0o600, "expected 32 bytes"),
])
def test_bad_key_files_are_refused_in_one_line(tmp_path: Path, content: str, mode: int,
                                               words: str) -> None:
    path = tmp_path / "key"
    path.write_text(content)
    os.chmod(path, mode)
    with pytest.raises(ValueError, match=words) as info:
        read_key(str(path))
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)


def test_a_missing_key_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="No such file"):
        read_key(str(tmp_path / "absent"))
