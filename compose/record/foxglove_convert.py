"""``cosim replay --to-foxglove``: an older recording rewritten with the Foxglove channels.

Recordings made before the recorder wrote Foxglove channels (or with ``--no-foxglove``)
hold only the raw channels, which the Foxglove app cannot decode. This feeds every raw
message, in file order, through the recorder itself (compose.record.recorder.McapRecorder), so
the output is what the recorder writes today: the raw channels byte for byte, the
Foxglove channels beside them and log time = simulation time. A damaged source gives
the messages :func:`~compose.record.replay.read_recording` could recover.
"""

from __future__ import annotations

from pathlib import Path

from mcap.records import Channel, Message

from compose.record.recorder import McapRecorder
from compose.record.replay import read_bytes, read_recording, records_of, walk
from protocol.errors import CosimError
from protocol.keys import RunKeys

__all__ = ["to_foxglove"]


def to_foxglove(source: str | Path, target: str | Path) -> tuple[int, int]:
    """Write ``target`` from ``source``; return (raw messages, Foxglove channels written)."""
    target = Path(target)
    if target.exists():
        raise CosimError(f"--to-foxglove: {target} exists (remove it or write elsewhere)")
    if Path(source).resolve() == target.resolve():
        raise CosimError("--to-foxglove: the output must be another file")
    scenario, run = read_recording(source)
    if run.run is None:
        raise CosimError(f"{source}: no cosim metadata (run name), so its keys are unknown")
    data = read_bytes(source)
    recorder = McapRecorder(target, RunKeys(run.run))
    raw = 0
    try:
        if scenario is not None:
            recorder.add_scenario(scenario, run.start_ns)
        channels: dict[int, Channel] = {}
        for record in records_of(data, walk(data)):
            if isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and record.channel_id in channels and (
                    channels[record.channel_id].schema_id == 0):
                # Receive time: log_time of older files; the recorder maps it to sim time.
                recorder.write(channels[record.channel_id].topic, record.data, record.log_time)
                raw += 1
    finally:
        recorder.close()
    return raw, recorder.foxglove_channels


