"""MAVLink 2 frames of fixed layout without pymavlink's per-byte Python.

pymavlink computes the frame's X.25 CRC byte by byte in Python unless the optional
``fastcrc`` is installed (~18 us for a 50-byte frame, most of a frame's parse or pack):
here it is :func:`binascii.crc_hqx` on bit-reversed bytes, the same CRC-16/MCRF4XX
(~0.8 us). :func:`unpack_frames` splits a payload into whole frames and unpacks each
straight into the message class pymavlink's ``decode`` builds, with the same attributes
(a per-class template, no ``__init__``); :func:`pack_frame` is pymavlink's ``_pack``
(trailing zeros trimmed, the CRC extra, the signature trailer and the signing
timestamp's step) on a ``struct`` of the layout. Only messages without arrays or strings
take this route; on anything unusual (v1, a bad magic, flag, length or CRC, an id not in
the dialect) :func:`unpack_frames` returns None and the caller lets pymavlink parse,
which names the fault. Tests compare the frames and messages with pymavlink's.
"""

from __future__ import annotations

import binascii
import hashlib
import struct
from dataclasses import dataclass
from functools import cache
from operator import itemgetter
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

__all__ = ["Layout", "layout", "pack_frame", "unpack_frames", "x25crc"]

MAGIC = 0xFD
SIGNED = 0x01
HEADER = struct.Struct("<BBBBBBBHB")
SIGNATURE_HEAD = struct.Struct("<BQ")
TRAILER = 13
REVERSED = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))
"""Each byte with its bits in reverse order."""


def x25crc(data: bytes) -> int:
    """CRC-16/MCRF4XX of ``data`` (MAVLink's X.25 CRC), computed in C.

    The reflected CRC (poly 0x8408) equals the plain CRC-CCITT (poly 0x1021, which
    ``crc_hqx`` computes) of the bit-reversed bytes, bit-reversed; the initial 0xFFFF
    reverses to itself.
    """
    c = binascii.crc_hqx(data.translate(REVERSED), 0xFFFF)
    return (REVERSED[c & 0xFF] << 8) | REVERSED[c >> 8]


@dataclass(frozen=True, slots=True)
class Layout:
    """What packing and unpacking one message id needs, read once from pymavlink's class."""

    cls: type[Any]
    msg_id: int
    wire: struct.Struct
    """The payload in wire order (pymavlink's ``unpacker``)."""
    extra: bytes
    """The CRC extra byte."""
    to_fields: Any
    """Wire-order values -> values in the class's ``fieldnames`` order."""
    fieldnames: tuple[str, ...]
    ordered: tuple[str, ...]
    """Field names in wire order."""
    template: dict[str, Any]
    """The instance attributes every decoded message of the class starts from."""


@cache
def layout(msg_id: int) -> Layout | None:
    """The layout of ``msg_id``, or None when it has arrays or strings (or is unknown)."""
    cls = mavlink2.mavlink_map.get(msg_id)
    if cls is None or sum(cls.lengths) != len(cls.lengths) or len(cls.lengths) < 2 or (
            "s" in cls.unpacker.format or "c" in cls.unpacker.format):
        return None
    sample = cls(*([0] * len(cls.fieldnames)))
    template = {k: v for k, v in vars(sample).items() if k not in cls.fieldnames}
    return Layout(cls, msg_id, cls.unpacker, bytes([cls.crc_extra]), itemgetter(*cls.orders),
                  tuple(cls.fieldnames), tuple(cls.ordered_fieldnames), template)


def unpack_frames(payload: bytes) -> list[Any] | None:
    """The messages of ``payload`` (whole MAVLink 2 frames), as pymavlink would decode
    them with a parser that holds no signing key; None when any frame is not simple."""
    messages = []
    new, header_cls = object.__new__, mavlink2.MAVLink_header
    start, end = 0, len(payload)
    while start < end:
        if end - start < 12 or payload[start] != MAGIC or payload[start + 2] & ~SIGNED:
            return None
        mlen, flags = payload[start + 1], payload[start + 2]
        crc_at = start + 10 + mlen
        stop = crc_at + 2 + (TRAILER if flags & SIGNED else 0)
        msg_id = payload[start + 7] | payload[start + 8] << 8 | payload[start + 9] << 16
        form = layout(msg_id)
        if stop > end or form is None:
            return None
        crc = payload[crc_at] | payload[crc_at + 1] << 8
        if x25crc(payload[start + 1:crc_at] + form.extra) != crc:
            return None
        body, size = payload[start + 10:crc_at], form.wire.size
        body = body + bytes(size - mlen) if mlen < size else body[:size]
        header = new(header_cls)
        header.__dict__ = {"mlen": mlen, "seq": payload[start + 4],
                           "srcSystem": payload[start + 5], "srcComponent": payload[start + 6],
                           "msgId": msg_id, "incompat_flags": flags,
                           "compat_flags": payload[start + 3]}
        state = dict(form.template)
        state.update(zip(form.fieldnames, form.to_fields(form.wire.unpack(body)), strict=True))
        frame = bytearray(payload[start:stop])
        state.update(_header=header, _msgbuf=frame, _payload=frame[6:10 + mlen], _crc=crc)
        msg = new(form.cls)
        msg.__dict__ = state
        messages.append(msg)
        start = stop
    return messages


def pack_frame(mav: Any, form: Layout, values: tuple[Any, ...]) -> bytes:
    """One frame of ``form`` with ``values`` (wire order) from pymavlink ``mav``'s
    system, component, sequence number and signing state, byte for byte as
    ``msg.pack(mav)`` (a signed frame steps ``mav.signing.timestamp`` as it does)."""
    payload = form.wire.pack(*values).rstrip(b"\0") or b"\0"
    signing = mav.signing
    signed = bool(signing.sign_outgoing)
    frame = HEADER.pack(MAGIC, len(payload), SIGNED if signed else 0, 0, mav.seq,
                        mav.srcSystem, mav.srcComponent, form.msg_id & 0xFFFF,
                        form.msg_id >> 16) + payload
    frame += x25crc(frame[1:] + form.extra).to_bytes(2, "little")
    if signed:
        frame += SIGNATURE_HEAD.pack(signing.link_id, signing.timestamp)[:7]
        frame += hashlib.sha256(signing.secret_key + frame).digest()[:6]
        signing.timestamp += 1
    return frame
