"""Zenoh plumbing every process shell shares: configs, the inbox, liveliness.

Config defaults follow docs/stack-notes.md's gotchas: peer mode, multicast scouting off (works in
containers and sandboxes), ``listen`` always set to loopback (Z1), and a 1 s link lease
so a frozen process is noticed in about a second rather than ten (Z7).

Subscriber callbacks run on Zenoh's threads and must neither block nor call Zenoh; the
:class:`Inbox` callback only appends ``(key, payload)`` to a thread-safe queue that the
process loop drains (Z2: an unread handler stalls the whole session).
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import zenoh

from protocol.errors import CosimError

__all__ = [
    "DEFAULT_ENDPOINT",
    "Inbox",
    "LivelinessWatch",
    "Received",
    "TransportOptions",
    "zenoh_config",
]

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where world_sim listens and the others connect when nothing else is said."""
LEASE_MS = 1000


@dataclass(frozen=True, slots=True)
class TransportOptions:
    """How a process joins the Zenoh network (CLI flags or a JSON5 file)."""

    config_file: str | None = None
    mode: str = "peer"
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    connect: tuple[str, ...] = ()


def zenoh_config(options: TransportOptions) -> zenoh.Config:
    """A :class:`zenoh.Config` from a JSON5 file, or the loopback peer defaults."""
    if options.config_file is not None:
        path = Path(options.config_file)
        if not path.is_file():
            raise CosimError(f"--zenoh-config: {path} does not exist")
        try:
            return zenoh.Config.from_file(str(path))
        except zenoh.ZError as exc:
            raise CosimError(f"--zenoh-config: {path}: {exc}") from None
    if options.mode not in ("peer", "client", "router"):
        raise CosimError(f"--zenoh-mode: {options.mode!r} is not peer, client or router")
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(options.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(options.listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(options.connect)))
    conf.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    return conf


@dataclass(frozen=True, slots=True)
class Received:
    """One sample handed from a Zenoh callback to the process loop."""

    key: str
    payload: bytes
    receive_ns: int = 0
    """Wall clock (ns) when the callback saw the sample: recorders log it."""


class Inbox:
    """A queue fed by subscriber callbacks and drained by the process loop."""

    def __init__(self, maxsize: int = 0) -> None:
        self._queue: queue.Queue[Received] = queue.Queue(maxsize)
        self.overflows = 0

    def callback(self, sample: zenoh.Sample) -> None:
        """Subscriber callback: copy the payload out and return at once."""
        item = Received(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns())
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.overflows += 1

    def get(self, timeout: float | None) -> Received | None:
        """The next sample, or None after ``timeout`` seconds."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def drain(self) -> list[Received]:
        """Every sample waiting now, oldest first, without blocking."""
        items: list[Received] = []
        while True:
            try:
                items.append(self._queue.get_nowait())
            except queue.Empty:
                return items


class LivelinessWatch:
    """Which liveliness tokens under a key expression are alive right now."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        self._alive: set[str] = set()
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._sub = session.liveliness().declare_subscriber(key_expr, self._on_sample,
                                                            history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._changed:
            key = str(sample.key_expr)
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(key)
            else:
                self._alive.discard(key)
            self._changed.notify_all()

    def alive(self) -> frozenset[str]:
        with self._lock:
            return frozenset(self._alive)

    def is_alive(self, key: str) -> bool:
        with self._lock:
            return key in self._alive

    def wait_for(self, keys: Sequence[str], timeout: float) -> bool:
        """Block until every key in ``keys`` is alive, or ``timeout`` s pass."""
        with self._changed:
            return self._changed.wait_for(lambda: self._alive.issuperset(keys), timeout)

    def undeclare(self) -> None:
        self._sub.undeclare()  # type: ignore[no-untyped-call]
