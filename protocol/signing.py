"""MAVLink 2 message signing: who may command the UGV when anyone can publish.

An unsecured Zenoh network (or a UDP link) lets anybody send frames that carry the
planner's own system/component ids, and ids are all an autopilot can check. A signed
frame carries a 13-byte trailer: link id, a 48-bit timestamp (10 us units since
2015-01-01) and the first 6 bytes of SHA-256(secret key + frame): only a holder of the
run's 32-byte key can make one, and the timestamp, strictly increasing per stream (link
id, system, component), makes a recorded frame useless a second time.

:class:`SignatureCheck` verifies the signature *before* it trusts the timestamp.
pymavlink's own ``MAVLink.check_signature`` stores a frame's timestamp before it
compares the digest, so one forged frame with a huge timestamp would make every genuine
frame after it look replayed; that is a way to stop the rover, and it is closed here.

The timestamps are wall-clock values the shells pass in: nothing the simulation
computes reads them, so a signed lockstep run follows the same trajectory as an
unsigned one.
"""

from __future__ import annotations

import hashlib
import hmac
from dataclasses import dataclass, field
from typing import Any

__all__ = ["KEY_BYTES", "NEW_STREAM_SLACK", "Refusal", "SignatureCheck", "Signing",
           "signing_timestamp"]

KEY_BYTES = 32
"""Length of a MAVLink 2 signing secret key (bytes)."""
EPOCH = 1420070400
"""2015-01-01T00:00:00Z as a Unix time (s): the origin of signing timestamps."""
TICKS_PER_SECOND = 100_000
"""Signing timestamps count 10 us units."""
NEW_STREAM_SLACK = 60 * TICKS_PER_SECOND
"""A stream never seen before may start at most a minute behind the receiver's clock
(the MAVLink signing rule): older is a recording played back to a fresh receiver."""
MAGIC_V2 = 0xFD
IFLAG_SIGNED = 0x01
TRAILER = 13
"""Bytes of the signature block: link id (1), timestamp (6), signature (6)."""


def signing_timestamp(unix_time: float) -> int:
    """The signing timestamp (10 us units since 2015-01-01) of a Unix time (s)."""
    return max(0, int((unix_time - EPOCH) * TICKS_PER_SECOND))


@dataclass(frozen=True, slots=True)
class Signing:
    """What a sender signs with: the run's secret key and its link id."""

    key: bytes = field(repr=False)
    """The 32-byte secret shared by the signer and the verifier (never logged)."""
    link_id: int = 0
    """MAVLink link id (0..255) in the trailer: a sender's streams are told apart by it."""

    def __post_init__(self) -> None:
        if len(self.key) != KEY_BYTES:
            raise ValueError(f"signing key: {len(self.key)} bytes, expected {KEY_BYTES}")
        if not 0 <= self.link_id <= 255:
            raise ValueError(f"signing link id: {self.link_id} is not in 0..255")


@dataclass(frozen=True, slots=True)
class Refusal:
    """Why a frame is not obeyed: ``kind`` is its counts key, ``why`` the log text."""

    kind: str
    """``unsigned``, ``bad_signature`` or ``replayed``."""
    why: str


def _what(msg: Any) -> str:
    """The log's name of a refused frame (built only for a refusal: every setpoint is
    checked)."""
    return f"{msg.get_type()} from system {msg.get_srcSystem()} component {msg.get_srcComponent()}"


class SignatureCheck:
    """Accepts a frame when it is signed with ``key`` and newer than its stream's last."""

    def __init__(self, key: bytes) -> None:
        Signing(key)  # the length check
        self._key = key
        self._newest: dict[tuple[int, int, int], int] = {}
        """(link id, system, component) -> timestamp of the newest frame accepted."""

    def refusal(self, msg: Any, now: int) -> Refusal | None:
        """None when ``msg`` (a parsed pymavlink message) may be obeyed, else why not.

        ``now`` is the receiver's signing timestamp (:func:`signing_timestamp`), used
        only for a stream's first frame.
        """
        frame = bytes(msg.get_msgbuf())
        if len(frame) < TRAILER + 12 or frame[0] != MAGIC_V2 or not frame[2] & IFLAG_SIGNED:
            return Refusal("unsigned", f"{_what(msg)} is not signed")
        # signature = first 6 bytes of sha256(secret_key + header..link id + timestamp)
        digest = hashlib.sha256(self._key + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(digest, frame[-6:]):
            return Refusal("bad_signature",
                           f"{_what(msg)}: the signature does not match the key")
        stream = (frame[-TRAILER], msg.get_srcSystem(), msg.get_srcComponent())
        stamp = int.from_bytes(frame[-12:-6], "little")
        newest = self._newest.get(stream)
        if newest is not None and stamp <= newest:
            return Refusal("replayed", f"{_what(msg)} link {stream[0]}: timestamp {stamp} is "
                                       f"not after {newest} (a replayed frame)")
        if newest is None and stamp + NEW_STREAM_SLACK < now:
            return Refusal("replayed", f"{_what(msg)} link {stream[0]}: a new stream "
                                       f"starting {(now - stamp) / TICKS_PER_SECOND:.0f} s "
                                       "in the past")
        self._newest[stream] = stamp
        return None
