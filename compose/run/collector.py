"""The launcher's own seat in the run: it watches truth, events and plans as they pass.

It collects the episode (for plots and equivalence checks) and renders the once-per-second
status line. Its subscribers deliver into Zenoh FIFO channels that :meth:`Collector.pump`
drains, not into Python callbacks: a sample wakes no thread of the launcher (a callback
woke its callback thread and its loop three times a frame, on the same two vCPUs as the
stack). Its memory stays flat over a long run (compose/run/compact.py): each pump decodes
the truths that came into compact arrays (every frame is kept, for the plot and the
equivalence checks) and keeps at most ``track_lists`` raw track-list payloads, evenly
spread over the run (the plot's), decoded when read; events and plans are small and kept
whole.
"""

from __future__ import annotations

import math
import time
from contextlib import ExitStack
from types import TracebackType
from typing import Any

import zenoh

from compose.run.compact import TRACK_LISTS_KEPT, ThinnedPayloads, TruthFrames
from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.maps import OccupancyMap
from protocol.messages import PlanState, TrackList, WorldEvent, WorldTruth
from protocol.shell.session import (
    LivelinessWatch,
    Received,
    TransportOptions,
    closed_at_exit,
    open_session,
)

__all__ = ["Collector"]

PEERS = ("world_sim", "uav_observer", "ugv_planner")
"""Processes whose samples the launcher collects."""
INBOX = 100_000
"""Samples a key's FIFO holds between pumps (a pump comes every 0.1 s): whole episodes, so
tests see every frame. A full FIFO would hold up the publishers (Zenoh's gotcha Z2)."""


class Collector:
    """A Zenoh session that records world truth, events, tracks and plans of one run."""

    def __init__(self, keys: RunKeys, endpoint: str, waypoints: tuple[tuple[float, float], ...],
                 client: bool = False, secure: str | None = None,
                 lowlatency: bool = False, peers: tuple[str, ...] = PEERS,
                 track_lists: int = TRACK_LISTS_KEPT, commander: str = "ugv_planner",
                 listen: str | None = None) -> None:
        """``listen``: the launcher's own endpoint (a peer's default: a free loopback port,
        TLS when ``endpoint`` is)."""
        self.keys, self.waypoints = keys, waypoints
        self._peers = {keys.alive(n) for n in peers}
        scheme = endpoint.split("/", 1)[0]
        ip = scheme if scheme in ("tcp", "tls") else "tcp"  # a socket path has no port 0
        own = listen if listen is not None else f"{ip}/127.0.0.1:0"
        listens = () if client else (own,)
        self._transport = TransportOptions(
            mode="client" if client else "peer", listen=listens, connect=(endpoint,),
            secure=secure, identity="launcher", lowlatency=lowlatency, commander=commander)
        self._kinds: dict[str, tuple[str, list[Any]]] = {
            key: (kind, []) for key, kind in keys.message_kinds().items()}
        self._waiting: list[Received] = []
        self._drops = 0
        self._truths = TruthFrames()
        self._tracks = ThinnedPayloads(track_lists)
        self._maps: list[OccupancyMap] = []
        self._last_tick = -1

    def __enter__(self) -> Collector:
        self._stack = ExitStack()
        self.session = self._stack.enter_context(closed_at_exit(open_session(self._transport)))
        k = self.keys
        self._subscribers = [
            (key, self._stack.enter_context(self.session.declare_subscriber(
                key, zenoh.handlers.FifoChannel(INBOX))))
            for key in (k.world_truth, k.world_events, k.ugv_plan, k.uav_tracks, k.uav_map)]
        # The launcher's token (world_sim waits for it) is declared once the others' tokens
        # are seen: a token seen means a link to its peer, so no early sample is missed.
        self._watch = self._stack.enter_context(LivelinessWatch(self.session, k.alive_all))
        self._token = False
        return self

    def _declare_when_linked(self) -> None:
        if not self._token and self._watch.alive().issuperset(self._peers):
            self._stack.enter_context(
                self.session.liveliness().declare_token(self.keys.alive("launcher")))
            self._token = True

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._stack.close()  # token, watch, subscribers, then the session

    def pump(self, timeout: float) -> None:
        """Sleep ``timeout`` s, then take what arrived; decoding waits for a reader."""
        self._declare_when_linked()
        if timeout > 0:
            time.sleep(timeout)
        for key, subscriber in self._subscribers:
            while (sample := subscriber.try_recv()) is not None:
                payload = sample.payload.to_bytes()
                if key == self.keys.uav_tracks:
                    self._tracks.append(payload)
                elif key == self.keys.uav_map:
                    self._take_map(payload)
                else:
                    self._waiting.append(Received(key, payload))
        self._decode_waiting()

    @property
    def truths(self) -> list[WorldTruth]:
        """Every frame's truth (built anew from the compact store at each read)."""
        self._decode_waiting()
        return list(self._truths)

    @property
    def events(self) -> list[WorldEvent]:
        return self._decoded(self.keys.world_events)

    @property
    def plans(self) -> list[PlanState]:
        return self._decoded(self.keys.ugv_plan)

    @property
    def tracks(self) -> list[TrackList]:
        """The kept track lists: all of a short run, at most ``track_lists`` evenly spread
        over a long one."""
        return self._tracks.decoded()[0]

    @property
    def maps(self) -> list[OccupancyMap]:
        """The drone's maps (``uav/map``, survey mode) that decode, oldest first."""
        return list(self._maps)

    def _take_map(self, payload: bytes) -> None:
        try:
            self._maps.append(decode(payload, OccupancyMap))
        except ProtocolError:
            self._drops += 1

    @property
    def drops(self) -> int:
        """Payloads that did not decode (of the track lists: of those kept)."""
        self._decode_waiting()
        return self._drops + self._tracks.decoded()[1]

    def _decoded(self, key: str) -> list[Any]:
        self._decode_waiting()
        return self._kinds[key][1]

    def _decode_waiting(self) -> None:
        for item in self._waiting:
            cls, into = self._kinds[item.key]
            try:
                message: Any = decode(item.payload, cls)
            except ProtocolError:
                self._drops += 1
                continue
            if isinstance(message, WorldTruth):
                if message.tick > self._last_tick:  # a resent frame (lockstep) is kept once
                    self._truths.append(message)
                    self._last_tick = message.tick
            else:
                into.append(message)
        self._waiting.clear()

    def _newest(self, key: str) -> Any | None:
        """The newest message on ``key`` (pump decoded all but the track lists)."""
        if key == self.keys.world_truth:
            return self._truths.frame(-1) if len(self._truths) else None
        if key == self.keys.uav_tracks:
            payload = self._tracks.newest()
            try:
                return None if payload is None else decode(payload, TrackList)
            except ProtocolError:
                return None
        done = self._kinds[key][1]
        return done[-1] if done else None

    def status_line(self) -> str:
        truth: WorldTruth | None = self._newest(self.keys.world_truth)
        if truth is None:
            return "waiting for the first frame..."
        plan: PlanState | None = self._newest(self.keys.ugv_plan)
        tracks: TrackList | None = self._newest(self.keys.uav_tracks)
        ugv = (truth.ugv.x, truth.ugv.y)
        nearest = min((math.dist(ugv, (o.x, o.y)) - o.radius for o in truth.obstacles),
                      default=math.inf)
        goal = math.dist(ugv, self.waypoints[min(truth.waypoint_index, len(self.waypoints) - 1)])
        return (f"tick {truth.tick:5d} t={truth.t:6.1f}s case {plan.case if plan else '-':>2} "
                f"nearest obstacle {nearest:5.2f} m  waypoint {truth.waypoint_index} "
                f"at {goal:5.2f} m  tracks {len(tracks.tracks) if tracks else 0}")
