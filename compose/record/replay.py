"""Read a recorder's MCAP file back: the scenario, the decoded messages, counts and drops.

Files cut short by a crash are read up to their last whole record (the recorder flushes
each chunk as it completes), so a replay of a crashed run shows everything but the last
chunk. A payload that fails to decode is counted per key and logged, never fatal.

Damaged files (flipped bytes, a zero-filled hole, a corrupt record length, a bad tail)
are read record by record: the walk over the top-level records stops at the first
record whose opcode or length cannot be right, and a record (a chunk, whose CRC is
checked) that does not parse is skipped and counted. :attr:`RecordedRun.damage` says, in
one line, what was wrong and where; :func:`read_recording` raises CosimError only when
no message could be read (``cosim replay`` then exits 2).
"""

from __future__ import annotations

import io
import logging
import struct
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, McapRecord, Message, Metadata
from mcap.stream_reader import breakup_chunk

from compose.record.recorder import MAVLINK, SCENARIO_ATTACHMENT
from protocol.codec import decode
from protocol.errors import CosimError, ProtocolError, ScenarioError
from protocol.mavlink import MavlinkParser
from protocol.messages import EventKind, PlanState, TrackList, WorldEvent, WorldTruth
from protocol.scenario import Scenario, from_dict

__all__ = ["RecordedRun", "Walk", "format_summary", "read_recording", "records_of",
           "walk", "whole_records"]

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"
RECORD_HEADER = struct.Struct("<BQ")
"""Every MCAP record starts with an opcode (uint8) and the body length (uint64 LE)."""
TRUNCATED = "truncated (no summary or footer): recovered every whole record"
OPCODES = frozenset(int(o) for o in Opcode)
READ_ERRORS = (McapError, ValueError, KeyError, IndexError, struct.error, EOFError,
               zstandard.ZstdError)
"""What the mcap record parsers raise on damaged bytes (CRC errors are ValueErrors)."""
OUTCOMES = {EventKind.COLLISION: "collision", EventKind.GOAL_REACHED: "success",
            EventKind.TIMEOUT: "timeout"}


@dataclass(slots=True)
class RecordedRun:
    """What a recording holds, decoded; the message lists are in receive order."""

    truths: list[WorldTruth] = field(default_factory=list)
    events: list[WorldEvent] = field(default_factory=list)
    tracks: list[TrackList] = field(default_factory=list)
    plans: list[PlanState] = field(default_factory=list)
    counts: Counter[str] = field(default_factory=Counter)
    """Messages per key."""
    drops: Counter[str] = field(default_factory=Counter)
    """Payloads per key that failed to decode (msgpack) or parse (MAVLink)."""
    mavlink_frames: Counter[str] = field(default_factory=Counter)
    foxglove: Counter[str] = field(default_factory=Counter)
    """Messages per Foxglove-schema channel (compose.record.foxglove_channels)."""
    run: str | None = None
    complete: bool = False
    """True when the file has its footer (the recorder closed it)."""
    start_ns: int = 0
    end_ns: int = 0
    """First and last publish time of the raw messages (ns, wall clock; 0 is unstamped)."""
    damage: str = ""
    """What is wrong with a damaged file, one line; empty when it read cleanly."""
    records: int = 0
    """Top-level records read (chunks count one each)."""

    @property
    def outcome(self) -> str:
        """success / collision / timeout from the first final event, else ``unfinished``."""
        for event in self.events:
            if event.kind in OUTCOMES:
                return OUTCOMES[event.kind]
        return "unfinished"

    @property
    def sim_duration(self) -> float:
        """Simulated time covered by the truths (s)."""
        return self.truths[-1].t - self.truths[0].t if self.truths else 0.0

    @property
    def wall_duration(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9


def read_bytes(path: str | Path) -> bytes:
    """The bytes of an MCAP file; CosimError (one line) for a missing file, a directory,
    an empty file or one that does not start with the MCAP magic."""
    where = Path(path)
    if where.is_dir():
        raise CosimError(f"{path}: is a directory, not an MCAP file")
    if not where.is_file():
        raise CosimError(f"{path}: no such file")
    data = where.read_bytes()
    if not data:
        raise CosimError(f"{path}: empty file (0 bytes), not an MCAP file")
    if not data.startswith(MAGIC):
        raise CosimError(f"{path}: not an MCAP file (no MCAP magic in its first 8 bytes)")
    return data


def read_recording(path: str | Path) -> tuple[Scenario | None, RecordedRun]:
    """The scenario (None when the recording has none) and the decoded messages; a
    damaged file gives what could be read and :attr:`RecordedRun.damage`."""
    data = read_bytes(path)
    found = walk(data)
    result = RecordedRun(complete=found.complete)
    scenario: Scenario | None = None
    channels: dict[int, Channel] = {}
    parser = MavlinkParser()
    for record in records_of(data, found, result):
        if isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message) and record.channel_id in channels:
            _add_message(result, channels[record.channel_id], record, parser)
        elif isinstance(record, Attachment) and record.name == SCENARIO_ATTACHMENT:
            scenario = _scenario_or_none(record.data, path, result)
        elif isinstance(record, Metadata) and record.name == "cosim":
            result.run = record.metadata.get("run")
    if result.damage and not result.counts:
        raise CosimError(f"{path}: {result.damage}; no message could be read")
    return scenario, result


@dataclass(frozen=True, slots=True)
class Walk:
    """The top-level records of a file: (opcode, body start, body end) each."""

    spans: tuple[tuple[int, int, int], ...]
    complete: bool
    """True when the walk reached the footer."""
    stopped: str = ""
    """What is wrong with the structure: the record the walk stopped at, or the tail."""


def walk(data: bytes) -> Walk:
    """The records of ``data`` up to the footer or the first that cannot be right: an
    unknown opcode (a flipped byte, a zero-filled hole) or a length past the end."""
    pos, spans = len(MAGIC), list[tuple[int, int, int]]()
    while pos + RECORD_HEADER.size <= len(data):
        opcode, length = RECORD_HEADER.unpack_from(data, pos)
        start = pos + RECORD_HEADER.size
        if opcode not in OPCODES:
            return Walk(tuple(spans), False, f"unknown record opcode {opcode:#04x} at byte "
                                             f"{pos} of {len(data)}")
        if start + length > len(data):
            return Walk(tuple(spans), False, _past_end(opcode, length, pos, len(data)))
        spans.append((opcode, start, start + length))
        pos = start + length
        if opcode == Opcode.FOOTER:
            return Walk(tuple(spans), True, _tail_damage(data, start, pos))
    return Walk(tuple(spans), False)


FOOTER = struct.Struct("<QQI")
"""Footer body: summary_start, summary_offset_start (uint64), summary_crc (uint32)."""


def _tail_damage(data: bytes, body: int, end: int) -> str:
    """What is wrong after the data section: the closing magic, the summary's CRC (the
    CRC32 of the summary and the footer up to the CRC field, MCAP spec)."""
    if data[end:] != MAGIC:
        return f"bad tail: no MCAP magic after the footer at byte {body}"
    if end - body < FOOTER.size:
        return f"bad footer at byte {body}: {end - body} bytes, not {FOOTER.size}"
    summary_start, _, crc = FOOTER.unpack_from(data, body)
    if summary_start == 0 or crc == 0:
        return ""
    if summary_start >= body or zlib.crc32(data[summary_start:body + 16]) != crc:
        return f"the summary (from byte {summary_start}) fails its CRC: not used"
    return ""


def _past_end(opcode: int, length: int, pos: int, size: int) -> str:
    """Why a record that runs past the end stopped the walk: a cut, or a bad length."""
    name = Opcode(opcode).name
    if length > size:  # no record of a file is longer than the file: the length is corrupt
        return f"{name} record at byte {pos} claims {length} bytes in a {size}-byte file"
    return f"truncated inside a {name} record at byte {pos} of {size}"


def whole_records(data: bytes) -> tuple[bytes, bool]:
    """``data`` cut after its last whole record, and whether it reached the footer."""
    found = walk(data)
    end = found.spans[-1][2] if found.spans else len(MAGIC)
    return (data if found.complete else data[:end]), found.complete


def records_of(data: bytes, found: Walk, run: RecordedRun | None = None
               ) -> Iterator[McapRecord]:
    """The records of the walk's spans (a chunk's records in its place); a record that
    does not parse is skipped and, with ``run``, counted in its damage line."""
    skipped: Counter[str] = Counter()
    for opcode, start, end in found.spans:
        try:
            parsed = _parse(opcode, data[start:end])
        except READ_ERRORS as exc:
            skipped[f"{Opcode(opcode).name} ({type(exc).__name__})"] += 1
            continue
        if run is not None:
            run.records += 1
        yield from parsed
    if run is not None:
        run.damage = _damage(found, skipped)


def _parse(opcode: int, body: bytes) -> list[McapRecord]:
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.CHUNK:
        return breakup_chunk(Chunk.read(stream), validate_crc=True)
    if opcode == Opcode.CHANNEL:
        return [Channel.read(stream)]
    if opcode == Opcode.MESSAGE:
        return [Message.read(stream, len(body))]
    if opcode == Opcode.ATTACHMENT:
        return [Attachment.read(stream)]
    if opcode == Opcode.METADATA:
        return [Metadata.read(stream)]
    return []  # the summary's indexes and statistics: a reader from the start needs none


def _damage(found: Walk, skipped: Counter[str]) -> str:
    parts = [found.stopped] if found.stopped else []
    if skipped:
        parts.append("skipped damaged " + ", ".join(f"{n} {what}" for what, n in
                                                     sorted(skipped.items())))
    return "; ".join(parts)


def _scenario_from(data: bytes, path: str | Path) -> Scenario:
    try:
        return from_dict(msgpack.unpackb(data, raw=False))
    except (ValueError, msgpack.UnpackException) as exc:
        raise ScenarioError(f"{path}: unreadable {SCENARIO_ATTACHMENT}: {exc}") from None


def _scenario_or_none(data: bytes, path: str | Path, run: RecordedRun) -> Scenario | None:
    """The attached scenario, or None (counted as a drop) when its bytes are damaged."""
    try:
        return _scenario_from(data, path)
    except ScenarioError as exc:
        run.drops[SCENARIO_ATTACHMENT] += 1
        log.warning("%s", exc)
        return None


def _add_message(run: RecordedRun, channel: Channel, msg: Message, parser: MavlinkParser) -> None:
    key = channel.topic
    if channel.schema_id != 0:  # a Foxglove channel: a view of the raw ones, not decoded here
        run.foxglove[key] += 1
        return
    run.counts[key] += 1
    # publish_time is wall clock in every recording (log_time may be simulation time).
    wall = msg.publish_time
    if wall > 0:  # 0: a message its producer did not stamp (the world's frame 0)
        run.start_ns = wall if run.start_ns == 0 else min(run.start_ns, wall)
        run.end_ns = max(run.end_ns, wall)
    kind = channel.metadata.get("kind")
    try:
        if kind is not None:
            _append(run, decode(msg.data, kind))
        elif channel.message_encoding == MAVLINK:
            run.mavlink_frames[key] += len(parser.parse(msg.data))
    except ProtocolError as exc:
        run.drops[key] += 1
        log.warning("%s: dropped message %d: %s", key, msg.sequence, exc)


def _append(run: RecordedRun, message: Any) -> None:
    lists: dict[type[Any], list[Any]] = {WorldTruth: run.truths, WorldEvent: run.events,
                                         TrackList: run.tracks, PlanState: run.plans}
    lists[type(message)].append(message)


def format_summary(path: str | Path, run: RecordedRun) -> str:
    """A few lines for a person: frames, outcome, duration, counts, drops."""
    end_t = run.truths[-1].t if run.truths else 0.0
    if run.damage:
        state = (f"damaged: {run.damage}; recovered {run.records} records, "
                 f"{run.counts.total()} messages")
    else:
        state = "complete" if run.complete else TRUNCATED
    lines = [
        f"recording {path}: run {run.run or '?'}, {state}",
        f"frames: {len(run.truths)}"
        + (f" (tick {run.truths[0].tick}..{run.truths[-1].tick})" if run.truths else ""),
        f"outcome: {run.outcome} at t={end_t:.1f} s",
        f"duration: {run.sim_duration:.1f} s simulated, {run.wall_duration:.1f} s wall",
        "messages per key:",
        *(f"  {key}: {n}" + (f" ({run.mavlink_frames[key]} MAVLink frames)"
                             if run.mavlink_frames[key] else "")
          for key, n in sorted(run.counts.items())),
        f"Foxglove channels: {len(run.foxglove)} ({run.foxglove.total()} messages)",
        f"decode drops: {run.drops.total()}"
        + "".join(f"\n  {key}: {n}" for key, n in sorted(run.drops.items())),
    ]
    return "\n".join(lines)
