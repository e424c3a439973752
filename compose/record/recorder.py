"""recorder process: writes every message of a run to an MCAP file (and MAVLink to a .tlog).

One MCAP channel per key, ``message_encoding`` "msgpack" or "mavlink2"; ``log_time`` is
simulation time (ns from t = 0: a message's own ``t``, else the newest frame's), or with
``--log-time receive`` the receive time (ns, wall clock); ``publish_time`` is the
message's ``stamp_ns`` when it decodes, else the receive time. Beside these raw channels
(the bit-exact record) go Foxglove-schema channels (compose.record.foxglove_channels) that the
Foxglove app decodes natively; ``--no-foxglove`` leaves them out. The scenario is stored
as the attachment ``scenario.msgpack`` (msgpack of :func:`protocol.scenario.to_dict`), so
a replay can draw the map. The MAVLink streams also go to a ``.tlog`` and to one per
vehicle (``run-ugv.tlog``, ``run-uav.tlog``; a fleet's ``run-ugv-<id>.tlog``,
``run-uav-<id>.tlog``), stamped with simulation time (compose.record.tlog). A fleet's
per-vehicle keys are known once the scenario is (``--scenario``, else fetched), and get
one Foxglove channel set per vehicle (compose.record.foxglove_fleet).

Crash safety: chunks are small (64 KiB) and the file object is flushed after every
write, so each finished chunk is in the kernel at once; a crash loses at most the
chunk being filled. ``cosim replay`` (compose.record.replay) reads such a truncated file.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any, BinaryIO

import msgpack
import zenoh
from mcap.writer import CompressionType, Writer

from compose.record.tlog import TlogFiles, tlog_routes, vehicle_paths
from protocol.codec import decode
from protocol.errors import CosimError, ExitCode, PeerUnavailable, ProtocolError
from protocol.fleet import is_fleet
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkParser
from protocol.messages import WorldTruth
from protocol.scenario import Scenario, to_dict
from protocol.shell.process import (
    Stopped,
    add_common_arguments,
    die_with_parent,
    fetch_scenario,
    install_stop_handlers,
    open_session,
    resolve_scenario,
    run_logged,
    transport_options,
)
from protocol.shell.session import Inbox

__all__ = ["CHUNK_SIZE", "SCENARIO_ATTACHMENT", "McapRecorder", "add_arguments", "main", "run",
           "sim_ns"]

log = logging.getLogger(__name__)

CHUNK_SIZE = 64 * 1024
"""Bytes of messages per MCAP chunk: what a crash can lose at most."""
SCENARIO_ATTACHMENT = "scenario.msgpack"
INBOX = 100_000
"""Samples waiting to be written at most; beyond, the oldest go (and the run is reported
incomplete: frames received < frames published)."""
MSGPACK = "msgpack"
MAVLINK = "mavlink2"
OPAQUE = "octet-stream"
SIM_TIME = "sim"
RECEIVE_TIME = "receive"


def sim_ns(t: float) -> int:
    """Simulation time (s) as a log time (ns)."""
    return max(0, round(t * 1e9))


def _foxglove_converter() -> Any | None:
    """A converter, or None (one warning) when foxglove-sdk is not installed."""
    try:
        from compose.record.foxglove_channels import FoxgloveConverter
    except ImportError as exc:
        log.warning("no Foxglove channels (pip install -e \".[view]\"): %s", exc)
        return None
    return FoxgloveConverter()


class McapRecorder:
    """Writes (key, payload, receive time) triples to MCAP, MAVLink frames also to a .tlog.

    No Zenoh and no clock: the caller supplies the receive time, so tests drive it directly.
    """

    def __init__(self, path: str | Path, keys: RunKeys, tlog_path: str | Path | None = None,
                 chunk_size: int = CHUNK_SIZE, foxglove: bool = True,
                 log_time: str = SIM_TIME) -> None:
        self._keys = keys
        self._kinds = keys.message_kinds()
        self._mavlink = frozenset(tlog_routes(keys))
        self._map_key = keys.uav_map
        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._tlog = TlogFiles(tlog_path, tlog_routes(keys)) if tlog_path else None
        self._writer = Writer(self._file, chunk_size=chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="uav-ugv-cosim recorder")
        self._writer.add_metadata("cosim", {"run": keys.run, "prefix": keys.prefix,
                                            "log_time": log_time})
        self._file.flush()
        self._sim_log_time = log_time == SIM_TIME
        self._sim_ns = 0
        """Log time of messages that carry no time of their own: the newest frame's."""
        self._foxglove = _foxglove_converter() if foxglove else None
        self._fleet: Any | None = None
        """A fleet's per-vehicle Foxglove channels (compose.record.foxglove_fleet)."""
        self._fox_channels: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._parser = MavlinkParser()
        self.messages = 0
        self.tlog_frames = 0
        self.bad_mavlink = 0
        self.truth_ticks: set[int] = set()
        """Frame ticks of the truths recorded: frames received vs published."""
        self._closed = False

    def add_scenario(self, scenario: Scenario, receive_ns: int) -> None:
        """Store the scenario as the ``scenario.msgpack`` attachment."""
        data = msgpack.packb(to_dict(scenario), use_bin_type=True)
        if self._foxglove is not None:
            self._foxglove.scenario = scenario
        if is_fleet(scenario):
            self._add_fleet(scenario)
        when = self._sim_ns if self._sim_log_time else receive_ns
        self._writer.add_attachment(create_time=receive_ns, log_time=when,
                                    name=SCENARIO_ATTACHMENT, media_type="application/msgpack",
                                    data=data)
        self._file.flush()

    def write(self, key: str, payload: bytes, receive_ns: int) -> None:
        """Record one sample; MAVLink frames are also appended to the tlog."""
        channel = self._channels.get(key)
        if channel is None:
            channel = self._register(key)
        seq = self._sequence[key] = self._sequence[key] + 1
        message = self._decode(key, payload)
        log_time = self._log_time(message, receive_ns)
        stamp = int(getattr(message, "stamp_ns", -1))
        self._writer.add_message(channel_id=channel, log_time=log_time, data=payload,
                                 publish_time=stamp if stamp >= 0 else receive_ns, sequence=seq)
        self.messages += 1
        if self._foxglove is not None:
            self._write_foxglove(self._foxglove_outs(key, payload, message), log_time)
        # Only finished chunks reach the file object; flushing when nothing is buffered
        # costs no system call, so this pushes each chunk to the kernel as it completes.
        self._file.flush()
        if key in self._mavlink and self._tlog is not None:
            self._write_tlog(key, payload, receive_ns)

    def _add_fleet(self, scenario: Scenario) -> None:
        """A fleet's per-vehicle keys: decoded, in the tlog per vehicle, on Foxglove."""
        from compose.record.foxglove_fleet import fleet_kinds

        routes = tlog_routes(self._keys, scenario)
        self._mavlink = frozenset(routes)
        self._kinds.update(fleet_kinds(scenario, self._keys))
        if self._tlog is not None:
            self._tlog.route(routes)
        if self._foxglove is not None:
            from compose.record.foxglove_fleet import FleetChannels

            self._fleet = FleetChannels(scenario, self._keys)

    @property
    def tlog_vehicle_files(self) -> list[Path]:
        """The per-vehicle tlogs written (none without a tlog)."""
        return [] if self._tlog is None else self._tlog.vehicle_files

    def _foxglove_outs(self, key: str, payload: bytes, message: Any | None) -> list[Any]:
        assert self._foxglove is not None
        outs = None if self._fleet is None else self._fleet.convert(key, payload, message)
        if outs is not None:
            return list(outs)
        if message is not None:
            return list(self._foxglove.convert(message))
        if key == self._map_key:
            from compose.record.foxglove_grid import map_outs  # the drone's map as a grid

            return list(map_outs(payload))
        return []

    @property
    def foxglove_channels(self) -> int:
        """Foxglove channels written so far."""
        return len(self._fox_channels)

    def close(self) -> None:
        """Write the MCAP summary and footer, and close both files (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._file.close()
            if self._tlog is not None:
                self._tlog.close()

    def _register(self, key: str) -> int:
        kind = self._kinds.get(key)
        encoding = MSGPACK if kind else MAVLINK if key in self._mavlink else OPAQUE
        metadata = {"kind": kind} if kind else {}
        channel = self._writer.register_channel(topic=key, message_encoding=encoding,
                                                schema_id=0, metadata=metadata)
        self._channels[key] = channel
        self._sequence[key] = 0
        return channel

    def _decode(self, key: str, payload: bytes) -> Any | None:
        kind = self._kinds.get(key)
        if kind is None:
            return None
        try:
            message: Any = decode(payload, kind)
        except ProtocolError as exc:
            log.debug("%s: recorded undecodable payload as is: %s", key, exc)
            return None
        if kind == "world_truth":
            self.truth_ticks.add(int(message.tick))
        return message

    def _log_time(self, message: Any | None, receive_ns: int) -> int:
        if not self._sim_log_time:
            return receive_ns
        if isinstance(message, WorldTruth):
            self._sim_ns = sim_ns(message.t)
        return sim_ns(message.t) if message is not None else self._sim_ns

    def _write_foxglove(self, outs: list[Any], log_time: int) -> None:
        for out in outs:
            channel = self._fox_channels.get(out.topic)
            if channel is None:
                channel = self._fox_channels[out.topic] = self._register_foxglove(out.topic)
            # Receive-time recordings keep one time base for every channel.
            when = out.log_time if self._sim_log_time else log_time
            self._writer.add_message(channel_id=channel, log_time=when, publish_time=when,
                                     data=out.data, sequence=0)
        self._file.flush()

    def _register_foxglove(self, topic: str) -> int:
        from compose.record.foxglove_channels import TOPICS
        from compose.record.foxglove_grid import GRID

        fleet = {} if self._fleet is None else self._fleet.topics
        t = GRID if topic == GRID.name else fleet.get(topic) or TOPICS[topic]
        schema = self._writer.register_schema(name=t.schema_name, encoding=t.schema_encoding,
                                              data=t.schema_data)
        return self._writer.register_channel(topic=t.name, message_encoding=t.message_encoding,
                                             schema_id=schema)

    def _write_tlog(self, key: str, payload: bytes, receive_ns: int) -> None:
        assert self._tlog is not None
        try:
            frames = self._parser.parse(payload)
        except ProtocolError as exc:
            self.bad_mavlink += 1
            log.warning("%s: not written to the tlog: %s", key, exc)
            return
        self._tlog.write(key, frames, receive_ns)  # also per vehicle, in simulation time
        self.tlog_frames += len(frames)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser)
    parser.add_argument("--out", metavar="MCAP",
                        help="MCAP file to write (default: <run>.mcap)")
    parser.add_argument("--tlog", metavar="TLOG",
                        help="tlog of the MAVLink streams (default: the --out path with .tlog)")
    parser.add_argument("--overwrite", action=argparse.BooleanOptionalAction, default=False,
                        help="replace existing output files (default: refuse)")
    parser.add_argument("--log-time", choices=[SIM_TIME, RECEIVE_TIME], default=SIM_TIME,
                        help="MCAP log time: simulation time (default) or receive time")
    parser.add_argument("--foxglove", action=argparse.BooleanOptionalAction, default=True,
                        help="also write Foxglove-schema channels (default: on)")
    parser.add_argument("--from-frame-0", action="store_true",
                        help="the run starts after this recorder joined (world_sim waits "
                             "for it): frames before the first one seen count as lost")
    parser.add_argument("--give-up", type=float, metavar="S",
                        help="exit 5 when no world_sim answers within S seconds (default: "
                             "wait until stopped)")


def run(args: argparse.Namespace) -> int:
    """Record until SIGINT/SIGTERM; return the exit status."""
    keys = RunKeys(args.run)
    out = Path(args.out or f"{args.run}.mcap")
    tlog = Path(args.tlog) if args.tlog else out.with_suffix(".tlog")
    _check_outputs([out, tlog, *vehicle_paths(tlog).values()], args.overwrite)
    stop = install_stop_handlers()
    die_with_parent()
    inbox = Inbox(INBOX)
    with open_session(transport_options(args, "recorder")) as session:
        scenario = (resolve_scenario(args, session, keys, stop)
                    if args.scenario is not None else None)  # a bad file fails before output
        if scenario is not None and is_fleet(scenario):
            names = sorted(set(tlog_routes(keys, scenario).values()))
            _check_outputs(list(vehicle_paths(tlog, names).values()), args.overwrite)
        recorder = McapRecorder(out, keys, tlog, foxglove=args.foxglove,
                                log_time=args.log_time)
        try:
            if scenario is not None:
                recorder.add_scenario(scenario, time.time_ns())
            with ExitStack() as subscribed:
                subscribed.enter_context(session.declare_subscriber(keys.all, inbox.callback))
                # Declared after the subscriber: once peers see the token, samples are recorded.
                with session.liveliness().declare_token(keys.alive("recorder")):
                    log.info("recording %s to %s and %s", keys.all, out, tlog)
                    _record(session, keys, inbox, recorder, stop, scenario is not None,
                            args.give_up)
                    subscribed.close()  # no more samples: write what is still queued
                    for item in inbox.drain():
                        recorder.write(item.key, item.payload, item.receive_ns)
        finally:
            recorder.close()
    log.info("wrote %d messages to %s, %d MAVLink frames to %s and per vehicle to %s (%d bad "
             "payloads)", recorder.messages, out, recorder.tlog_frames, tlog,
             " and ".join(str(p) for p in recorder.tlog_vehicle_files), recorder.bad_mavlink)
    return _report_frames(recorder.truth_ticks, inbox, args.from_frame_0)


def _check_outputs(paths: list[Path], overwrite: bool) -> None:
    for path in paths:
        if path.exists() and not overwrite:
            raise CosimError(f"{path} exists; pass --overwrite to replace it")
        if not path.parent.is_dir():
            raise CosimError(f"{path}: folder {path.parent} does not exist")


def frames_published(ticks: set[int], from_frame_0: bool) -> int:
    """Frames world_sim published while recording: ticks are contiguous from 0."""
    if not ticks:
        return 0
    return max(ticks) + 1 - (0 if from_frame_0 else min(ticks))


def _report_frames(ticks: set[int], inbox: Inbox, from_frame_0: bool) -> int:
    published = frames_published(ticks, from_frame_0)
    line = (f"frames received {len(ticks)} of {published} published "
            f"({inbox.overflows} samples dropped by a full inbox, {inbox.oversized} oversized)")
    if len(ticks) == published and not inbox.overflows:
        log.info("%s", line)
        return ExitCode.SUCCESS
    log.error("incomplete recording: %s", line)
    return ExitCode.RECORDING_INCOMPLETE


QUIET_WARNING = 10.0
"""Seconds of silence after which the recorder says it hears nothing."""


def _record(session: zenoh.Session, keys: RunKeys, inbox: Inbox, recorder: McapRecorder,
            stop: threading.Event, have_scenario: bool, give_up: float | None) -> None:
    next_fetch = started = time.monotonic()
    warned = False
    while not stop.is_set():
        quiet = time.monotonic() - started if recorder.messages == 0 else 0.0
        if give_up is not None and quiet > give_up:
            raise PeerUnavailable(f"nothing on {keys.all} after {give_up:g} s: is world_sim "
                                  f"running with --run {keys.run} and reachable endpoints?")
        if quiet > QUIET_WARNING and not warned:
            warned = True
            log.warning("nothing on %s after %.0f s yet: is world_sim running with --run %s?",
                        keys.all, QUIET_WARNING, keys.run)
        item = inbox.get(timeout=0.1)
        if item is not None:
            for each in (item, *inbox.drain()):
                recorder.write(each.key, each.payload, each.receive_ns)
        if not have_scenario and time.monotonic() >= next_fetch:
            # Samples keep queueing (with their receive times) while the query waits.
            try:
                recorder.add_scenario(fetch_scenario(session, keys, stop, timeout=0.5),
                                      time.time_ns())
                have_scenario = True
            except Stopped:
                return
            except CosimError as exc:
                log.info("no scenario yet (retrying in 5 s): %s", exc)
                next_fetch = time.monotonic() + 5.0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="recorder", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run_logged("recorder", parser.parse_args(argv), run)


if __name__ == "__main__":
    sys.exit(main())
