"""view process: a run's Foxglove channels, live, on a Foxglove WebSocket server.

It joins the run like the recorder, turns truth, tracks, plans and events into the same
Foxglove channels the recorder writes (compose.record.foxglove_channels) and serves them on
``ws://127.0.0.1:PORT`` (Foxglove app: Open connection -> Foxglove WebSocket). A realtime
run is streamed as it happens. A lockstep run is faster than anyone can watch, so its
messages are queued and played at ``--rate`` times simulated speed, from the first
client's subscription (or after ``--wait`` seconds without one). The process exits
``--linger`` seconds after it has shown the episode's end, or on SIGINT/SIGTERM.
A fleet's vehicles each get their channel set as the recorder writes it
(compose.record.foxglove_fleet), advertised when the vehicle's first message comes.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from contextlib import ExitStack
from typing import Any

import foxglove
import zenoh
from foxglove.websocket import ChannelView, Client, ServerListener

from compose.record.foxglove_channels import TOPICS, FoxgloveConverter, Out, Topic
from compose.record.foxglove_fleet import FleetChannels, fleet_kinds
from compose.record.foxglove_grid import GRID, map_outs
from protocol.codec import decode
from protocol.errors import CosimError, ExitCode, ProtocolError
from protocol.fleet import is_fleet
from protocol.keys import RunKeys
from protocol.messages import EventKind, WorldEvent
from protocol.shell.process import (
    add_common_arguments,
    die_with_parent,
    fetch_scenario,
    install_stop_handlers,
    resolve_scenario,
    run_logged,
    transport_options,
)
from protocol.shell.session import Inbox, open_session

__all__ = ["DEFAULT_PORT", "Player", "add_arguments", "main", "run"]

log = logging.getLogger(__name__)

DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port."""
FINAL = (EventKind.GOAL_REACHED, EventKind.COLLISION, EventKind.TIMEOUT)


class Player:
    """Releases converted messages: at once (live) or paced by their simulation time."""

    def __init__(self, live: bool, rate: float) -> None:
        self.live, self.rate = live, rate
        self.queue: deque[Out] = deque()
        self.started: float | None = None
        self.ended_at: float | None = None
        """Wall time (monotonic) at which the episode's last event was released."""

    def start(self, now: float) -> None:
        if self.started is None:
            self.started = now

    def due(self, now: float) -> list[Out]:
        """The queued messages whose time has come."""
        if self.started is None:
            return []
        horizon = None if self.live else (now - self.started) * self.rate * 1e9
        out = []
        while self.queue and (horizon is None or self.queue[0].log_time <= horizon):
            out.append(self.queue.popleft())
        return out


class _Subscribed(ServerListener):
    """Server listener: notes the first subscription (a client is watching); the other
    callbacks keep the SDK's defaults."""

    def __init__(self) -> None:
        self.event = threading.Event()

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.event.set()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser)
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help="WebSocket port on 127.0.0.1 (default: %(default)s; 0: any free)")
    parser.add_argument("--rate", type=float, default=1.0,
                        help="lockstep playback speed, x simulated time (default: 1)")
    parser.add_argument("--wait", type=float, default=60.0, metavar="S",
                        help="lockstep: start playing after S s without a client (default: 60)")
    parser.add_argument("--linger", type=float, default=5.0, metavar="S",
                        help="keep serving S s after the episode's end (default: 5)")


def _channel(t: Topic, context: foxglove.Context) -> foxglove.Channel:
    return foxglove.Channel(t.name, message_encoding=t.message_encoding,
                            schema=foxglove.Schema(name=t.schema_name, encoding=t.schema_encoding,
                                                   data=t.schema_data), context=context)


def _channels(context: foxglove.Context) -> dict[str, foxglove.Channel]:
    return {t.name: _channel(t, context) for t in (*TOPICS.values(), GRID)}


@dataclasses.dataclass
class _Sinks:
    """The served channels, a fleet's per-vehicle ones added as they first come."""

    context: foxglove.Context
    channels: dict[str, foxglove.Channel]
    fleet: FleetChannels | None = None
    """A fleet scenario's per-vehicle channels."""

    def log(self, out: Out) -> None:
        channel = self.channels.get(out.topic)
        if channel is None:
            assert self.fleet is not None, out.topic  # the one-vehicle ones are all served
            channel = self.channels[out.topic] = _channel(self.fleet.topics[out.topic],
                                                          self.context)
        channel.log(out.data, log_time=out.log_time)

    def outs(self, key: str, payload: bytes, message: Any | None) -> list[Out] | None:
        """A fleet vehicle's messages (None: not a vehicle's key)."""
        return None if self.fleet is None else self.fleet.convert(key, payload, message)


def _session(args: argparse.Namespace) -> zenoh.Session:
    # connect retries while world_sim is not listening yet (a lockstep run does not wait)
    return open_session(dataclasses.replace(transport_options(args, "view"), connect_retry=True))


def run(args: argparse.Namespace) -> int:
    """Serve the run until its end has been shown (plus --linger) or until stopped."""
    if args.rate <= 0:
        raise CosimError("--rate must be > 0")
    keys = RunKeys(args.run)
    stop = install_stop_handlers()
    die_with_parent()
    context, listener = foxglove.Context(), _Subscribed()
    channels = _channels(context)
    try:
        server = foxglove.start_server(host="127.0.0.1", port=args.port, context=context,
                                       server_listener=listener, name=f"cosim {keys.run}")
    except RuntimeError as exc:
        raise CosimError(f"cannot serve on 127.0.0.1:{args.port}: {exc}") from None
    log.info("serving ws://127.0.0.1:%d", server.port)
    inbox = Inbox(100_000)
    try:
        with _session(args) as session:
            scenario = (resolve_scenario(args, session, keys, stop) if args.scenario
                        else fetch_scenario(session, keys, stop))
            sinks = _Sinks(context, channels)
            if is_fleet(scenario):
                sinks.fleet = FleetChannels(scenario, keys)
            with ExitStack() as subs:
                for key in (*keys.message_kinds(), keys.uav_map,
                            *(sinks.fleet.routes if sinks.fleet else ())):
                    subs.enter_context(session.declare_subscriber(key, inbox.callback))
                # frame 0 waits for this token (cosim up --view): the episode is not over
                # before the view has subscribed, however slowly it started
                subs.enter_context(session.liveliness().declare_token(keys.alive("view")))
                player = Player(scenario.timing.mode == "realtime", args.rate)
                _serve(inbox, keys, FoxgloveConverter(scenario), player, sinks, listener,
                       stop, args)
    finally:
        server.stop()
    return ExitCode.SUCCESS


def _serve(inbox: Inbox, keys: RunKeys, converter: FoxgloveConverter, player: Player,
           sinks: _Sinks, listener: _Subscribed, stop: threading.Event,
           args: argparse.Namespace) -> None:
    kinds = keys.message_kinds()
    if sinks.fleet is not None:
        kinds.update(fleet_kinds(sinks.fleet.scenario, keys))
    began = time.monotonic()
    final_queued = False
    while not stop.is_set():
        now = time.monotonic()
        if player.live or listener.event.is_set() or now - began > args.wait:
            player.start(now)
        for item in inbox.drain():
            if item.key == keys.uav_map:
                player.queue.extend(map_outs(item.payload))
                continue
            try:
                message: Any = (decode(item.payload, kinds[item.key]) if item.key in kinds
                                else None)
            except ProtocolError as exc:
                log.warning("%s: not shown: %s", item.key, exc)
                continue
            vehicle = sinks.outs(item.key, item.payload, message)
            player.queue.extend(converter.convert(message) if vehicle is None else vehicle)
            final_queued |= isinstance(message, WorldEvent) and message.kind in FINAL
        for out in player.due(now):
            sinks.log(out)
        if final_queued and not player.queue and player.ended_at is None:
            player.ended_at = now
            log.info("shown the episode's end; serving %.0f s more", args.linger)
        if player.ended_at is not None and now - player.ended_at >= args.linger:
            return
        stop.wait(0.02)  # the playback clock's tick


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="view", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run_logged("view", parser.parse_args(argv), run)


if __name__ == "__main__":
    sys.exit(main())
