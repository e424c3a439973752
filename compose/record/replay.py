"""Read a recorder's MCAP file back: the scenario, the decoded messages, counts and drops.

Files cut short by a crash are read up to their last whole record (the recorder flushes
each chunk as it completes), so a replay of a crashed run shows everything but the last
chunk. A payload that fails to decode is counted per key and logged, never fatal.
"""

from __future__ import annotations

import io
import logging
import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from compose.record.recorder import MAVLINK, SCENARIO_ATTACHMENT
from protocol.codec import decode
from protocol.errors import CosimError, ProtocolError, ScenarioError
from protocol.mavlink import MavlinkParser
from protocol.messages import EventKind, PlanState, TrackList, WorldEvent, WorldTruth
from protocol.scenario import Scenario, from_dict

__all__ = ["RecordedRun", "format_summary", "read_recording", "whole_records"]

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"
RECORD_HEADER = struct.Struct("<BQ")
"""Every MCAP record starts with an opcode (uint8) and the body length (uint64 LE)."""
TRUNCATED = "truncated (no summary or footer): recovered every whole record"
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
    """First and last publish time of the raw messages (ns, wall clock)."""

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


def read_recording(path: str | Path) -> tuple[Scenario | None, RecordedRun]:
    """The scenario (None when the recording has none) and the decoded messages."""
    if not Path(path).is_file():
        raise CosimError(f"{path}: no such file")
    data = Path(path).read_bytes()
    if not data.startswith(MAGIC):
        raise CosimError(f"{path}: not an MCAP file")
    whole, complete = whole_records(data)
    result = RecordedRun(complete=complete)
    scenario: Scenario | None = None
    channels: dict[int, Channel] = {}
    parser = MavlinkParser()
    try:
        for record in StreamReader(io.BytesIO(whole)).records:
            if isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                _add_message(result, channels[record.channel_id], record, parser)
            elif isinstance(record, Attachment) and record.name == SCENARIO_ATTACHMENT:
                scenario = _scenario_from(record.data, path)
            elif isinstance(record, Metadata) and record.name == "cosim":
                result.run = record.metadata.get("run")
    except EndOfFile:
        if complete:
            raise CosimError(f"{path}: ends inside a record") from None
    if not complete:
        log.warning("%s: no footer (the recorder did not close it); read %d messages",
                    path, result.counts.total())
    return scenario, result


def whole_records(data: bytes) -> tuple[bytes, bool]:
    """``data`` cut after its last whole record, and whether it reached the footer."""
    pos = len(MAGIC)
    while pos + RECORD_HEADER.size <= len(data):
        opcode, length = RECORD_HEADER.unpack_from(data, pos)
        end = pos + RECORD_HEADER.size + length
        if end > len(data):
            break
        pos = end
        if opcode == Opcode.FOOTER:
            return data, True
    return data[:pos], False


def _scenario_from(data: bytes, path: str | Path) -> Scenario:
    try:
        return from_dict(msgpack.unpackb(data, raw=False))
    except (ValueError, msgpack.UnpackException) as exc:
        raise ScenarioError(f"{path}: unreadable {SCENARIO_ATTACHMENT}: {exc}") from None


def _add_message(run: RecordedRun, channel: Channel, msg: Message, parser: MavlinkParser) -> None:
    key = channel.topic
    if channel.schema_id != 0:  # a Foxglove channel: a view of the raw ones, not decoded here
        run.foxglove[key] += 1
        return
    run.counts[key] += 1
    # publish_time is wall clock in every recording (log_time may be simulation time).
    wall = msg.publish_time
    run.start_ns = wall if run.counts.total() == 1 else min(run.start_ns, wall)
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
    lines = [
        f"recording {path}: run {run.run or '?'}, "
        f"{'complete' if run.complete else TRUNCATED}",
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
