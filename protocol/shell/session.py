"""Zenoh plumbing every process shell shares: configs, the inbox, liveliness.

Config defaults follow docs/stack-notes.md's gotchas: peer mode, multicast scouting off (works in
containers and sandboxes), ``listen`` always set to loopback (Z1), and a 1 s link lease
so a frozen process is noticed in about a second rather than ten (Z7).

Subscriber callbacks run on Zenoh's threads and must never block; the :class:`Inbox`
callback appends ``(key, payload)`` to a thread-safe queue that the process loop drains
(Z2: an unread handler stalls the whole session). A process may let the callback do the
loop's work for a frame itself (:attr:`Inbox.direct`: decode, compute, ``put``, as the
benchmark's relay floor does), under a lock it only tries, never waits for.
"""

from __future__ import annotations

import json
import logging
import re
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Self, TypeVar

import zenoh

from protocol.codec import MAX_PAYLOAD_BYTES
from protocol.errors import CosimError, PeerUnavailable
from protocol.keys import ROOT
from protocol.shell.certs import IDENTITIES, cert_paths, vehicle_identities
from protocol.shell.trace import TRACE, mark

__all__ = [
    "closed_at_exit",
    "DEFAULT_ENDPOINT",
    "Declarations",
    "DEFAULT_SECURE_ENDPOINT",
    "Inbox",
    "LivelinessWatch",
    "SharedStep",
    "Received",
    "TransportOptions",
    "access_control",
    "check_endpoint",
    "open_session",
    "take",
    "zenoh_config",
    "zenoh_error",
]

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where world_sim listens and the others connect when nothing else is said."""
DEFAULT_SECURE_ENDPOINT = "tls/127.0.0.1:7447"
LEASE_MS = 1000
CONNECT_RETRY = '{"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}'
"""Connect retries while the peer is not listening yet: a viewer started with the run links
within 0.1 s of world_sim instead of Zenoh's 1-4 s."""
GREATER_ZID = '{"peer": {"to_peer": "greater-zid"}}'
"""Gossip autoconnect of a lowlatency peer that listens: of two peers that learn of each
other, only the one with the greater Zenoh id dials. With the default ``always`` both dial
at once; the default transport sorts the two links out, the lowlatency one does not (a
link's stream is read as garbage, "Batch len is invalid", and both transports close: 4 of
15 four-peer meshes lost a pair). A peer that does not listen keeps ``always``: nobody can
dial it, so it must dial everyone itself."""
LOWLATENCY_PAYLOAD_MAX = 48 * 1024
"""Largest payload (bytes) a lowlatency link carries: it does not fragment, and a sample
that does not fit one batch (64 KiB, 48 KiB on some accepted links) is lost with its link."""
INBOX_SIZE = 1024
"""Samples an inbox holds before it drops the oldest."""
T = TypeVar("T")
MAX_PAYLOAD = MAX_PAYLOAD_BYTES
"""Largest payload an inbox takes: the codec's own cap (bigger cannot decode)."""


@dataclass(frozen=True, slots=True)
class TransportOptions:
    """How a process joins the Zenoh network (CLI flags or a JSON5 file)."""

    config_file: str | None = None
    mode: str = "peer"
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    connect: tuple[str, ...] = ()
    secure: str | None = None
    """Folder of the run's certificates (``cosim certs``): TLS with mutual auth + the ACL."""
    identity: str = ""
    """This process's name, the common name of its certificate (secure only)."""
    commander: str = "ugv_planner"
    """The identity the run's ACL lets put ``ugv/mavlink/command`` (secure only)."""
    connect_retry: bool = False
    """Retry the connect endpoints (100 ms, backing off to 500 ms) until they answer."""
    lowlatency: bool = False
    """Zenoh's lowlatency unicast transport (QoS off, as it requires): a sample is written
    on the caller's thread instead of a queue and a tx thread, but no payload above
    LOWLATENCY_PAYLOAD_MAX can be sent. A link between a lowlatency session and a default
    one works (it falls back), so a viewer started by hand joins either kind of run."""


_ENDPOINT = re.compile(r"(tcp|tls|udp|quic)/(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(\d+)(#.*)?")


def check_endpoint(endpoint: str) -> str:
    """``endpoint`` when it is PROTOCOL/HOST:PORT with a port in 0..65535, else one line.

    Zenoh itself waits (peer mode) or retries for 30 s on a malformed locator.
    """
    match = _ENDPOINT.fullmatch(endpoint)
    if endpoint.startswith(("unixsock-stream/", "ws/", "serial/")):
        return endpoint
    if match is None:
        raise CosimError(f"endpoint {endpoint!r} is not PROTOCOL/HOST:PORT, e.g. "
                         "tcp/127.0.0.1:7447")
    if int(match.group(3)) > 65535:
        raise CosimError(f"endpoint {endpoint!r}: port {match.group(3)} is not 0-65535")
    return endpoint


def zenoh_config(options: TransportOptions) -> zenoh.Config:
    """A :class:`zenoh.Config` from a JSON5 file, or the loopback peer defaults."""
    if options.config_file is not None:
        path = Path(options.config_file)
        if not path.is_file():
            raise CosimError(f"--zenoh-config: {path} does not exist")
        try:
            conf = zenoh.Config.from_file(str(path))
        except zenoh.ZError as exc:
            raise CosimError(f"--zenoh-config: {path}: {exc}") from None
        if options.secure is not None:  # the file's endpoints must be tls/ themselves
            _secure(conf, TransportOptions(secure=options.secure, identity=options.identity,
                                           listen=(), connect=(),
                                           commander=options.commander))
        if options.lowlatency:
            _lowlatency(conf)
        return conf
    if options.mode not in ("peer", "client", "router"):
        raise CosimError(f"--zenoh-mode: {options.mode!r} is not peer, client or router")
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(options.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(options.listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(options.connect)))
    conf.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    if options.connect_retry:
        conf.insert_json5("connect/retry", CONNECT_RETRY)
    if options.secure is not None:
        _secure(conf, options)
    if options.lowlatency:
        _lowlatency(conf)
    return conf


def _lowlatency(conf: zenoh.Config) -> None:
    """The lowlatency transport, and what it needs: QoS off, one dialler per peer pair."""
    conf.insert_json5("transport/unicast/lowlatency", "true")
    conf.insert_json5("transport/unicast/qos/enabled", "false")
    if json.loads(conf.get_json("listen/endpoints") or "null") != []:  # unset: it listens
        conf.insert_json5("scouting/gossip/autoconnect_strategy", GREATER_ZID)


def open_session(options: TransportOptions) -> zenoh.Session:
    """``zenoh.open`` with its failures (port in use, bad endpoint) as a CosimError."""
    try:
        return zenoh.open(zenoh_config(options))
    except zenoh.ZError as exc:
        where = (f"config {options.config_file}" if options.config_file else
                 f"{options.mode}, listen {list(options.listen)}, connect "
                 f"{list(options.connect)}")
        # A client that reaches no router is a missing peer (exit 5), not bad input.
        kind = PeerUnavailable if "Unable to connect" in str(exc) else CosimError
        raise kind(f"cannot open the Zenoh session ({where}): {zenoh_error(exc)}") from None


@contextmanager
def closed_at_exit(session: zenoh.Session) -> Iterator[zenoh.Session]:
    """``session``, closed on leaving; a close that times out (a loaded machine, a peer
    gone) is logged, not raised: what the session carried is already taken, and the
    process's end drops what is left."""
    try:
        yield session
    finally:
        try:
            session.close()  # type: ignore[no-untyped-call]
        except zenoh.ZError as exc:
            if "timed out" not in str(exc):
                raise
            logging.getLogger(__name__).warning("zenoh session close: %s", zenoh_error(exc))


_RUST_PLACE = re.compile(r"\s*at \S+\.rs:\d+(:\d+)?\.?")


def zenoh_error(exc: BaseException) -> str:
    """Zenoh's error text without the Rust source paths it appends ("at src/x.rs:12.")."""
    return _RUST_PLACE.sub("", str(exc)).strip()


def _secure(conf: zenoh.Config, options: TransportOptions) -> None:
    """mTLS on every link with this identity's certificate, and the run's ACL."""
    plain = [e for e in (*options.listen, *options.connect) if not e.startswith("tls/")]
    if plain:
        raise CosimError(f"--secure: endpoint {plain[0]} is not tls/HOST:PORT (a secured "
                         "process speaks TLS only)")
    paths = cert_paths(options.secure or "", options.identity)
    tls = {"root_ca_certificate": str(paths.ca), "enable_mtls": True,
           "listen_certificate": str(paths.certificate), "listen_private_key": str(paths.key),
           "connect_certificate": str(paths.certificate), "connect_private_key": str(paths.key),
           "verify_name_on_connect": True}
    conf.insert_json5("transport/link/tls", json.dumps(tls))
    mode = json.loads(conf.get_json("mode") or '"peer"') or "peer"
    identities = (*IDENTITIES, *vehicle_identities(options.secure or ""))
    conf.insert_json5("access_control", json.dumps(access_control(
        identities, mode=mode, commander=options.commander)))


PUBLISHERS = {
    "world_sim": ("world/**", "ugv/mavlink/telemetry", "uav/mavlink"),
    "uav_observer": ("uav/tracks",),
    "ugv_observer": ("ugv/tracks",),
    "ugv_planner": ("ugv/mavlink/command", "ugv/plan"),
}
"""Who may put what (keys under ``cosim/<run>/``); every other put is denied. The command
key is the commander's alone (:data:`COMMANDERS`): this is the planner's when it commands."""
COMMAND = "ugv/mavlink/command"
COMMANDERS = ("ugv_planner", "ros2_bridge")
"""Who may be a run's commander: the one identity that may put :data:`COMMAND`."""
FORWARDS = ("world/**", "ugv/mavlink/telemetry", "uav/mavlink", "uav/tracks",
            "ugv/tracks", "ugv/mavlink/command", "ugv/plan")
"""What the router may bring in to a client (the leaves' keys, checked by the router on
its own ingress): a client's only link is to the router, so everything reaches it as the
router's. Nowhere else may the router's certificate put anything."""
FLEET_FORWARDS = ("ugv/*/mavlink/telemetry", "uav/*/mavlink", "uav/*/tracks",
                  "ugv/*/tracks", "ugv/*/mavlink/command", "ugv/*/plan")
"""What it may bring in too in a run with fleet vehicles: every vehicle's keys."""
VEHICLE_PUBLISHERS = {"ugv_planner": "ugv/{}/mavlink/command ugv/{}/plan",
                      "ugv_observer": "ugv/{}/tracks", "uav_observer": "uav/{}/tracks"}
"""What a fleet vehicle's process (``<base>-<vehicle id>``) may put: its own vehicle's
keys only, so a planner commands only its own UGV."""
FLEET_WORLD = ("ugv/*/mavlink/telemetry", "uav/*/mavlink")
"""What world_sim may put too in a run with fleet vehicles: every vehicle's telemetry."""
ROUTER = "router"
DECLARATIONS = ["declare_subscriber", "declare_queryable", "query",
                "declare_liveliness_subscriber", "liveliness_query"]


def _rule(rule_id: str, messages: list[str], flows: list[str], key_exprs: list[str]
          ) -> dict[str, object]:
    return {"id": rule_id, "messages": messages, "flows": flows, "permission": "allow",
            "key_exprs": key_exprs}


def _owned(name: str, commander: str, fleet: bool = False) -> list[dict[str, object]]:
    """Rules of what ``name`` alone may send in: its puts and its liveliness tokens
    (``fleet``: the run has fleet vehicles, whose telemetry world_sim puts)."""
    tokens = [f"{ROOT}/*/alive/{name}"]
    if name == "world_sim":
        tokens.append(f"{ROOT}/*/identity/world_sim/**")
    rules = [_rule(f"token_{name}", ["liveliness_token"], ["ingress"], tokens)]
    chunks = [c for c in PUBLISHERS.get(name, ())
              if c != COMMAND or name == commander or name not in COMMANDERS]
    if name == commander and COMMAND not in chunks:
        chunks.insert(0, COMMAND)
    base, _, vehicle = name.partition("-")
    if vehicle and base in VEHICLE_PUBLISHERS:
        chunks = VEHICLE_PUBLISHERS[base].format(vehicle, vehicle).split()
    if fleet and name == "world_sim":
        chunks += FLEET_WORLD
    if chunks:
        rules.append(_rule(f"put_{name}", ["put", "delete"], ["ingress"],
                           [f"{ROOT}/*/{chunk}" for chunk in chunks]))
    if name == "world_sim":
        rules.append(_rule("reply_world_sim", ["reply"], ["ingress"],
                           [f"{ROOT}/*/world/scenario"]))
    return rules


def _forwarded(fleet: bool = False) -> list[dict[str, object]]:
    """Rules of what a client lets its router bring in: the leaves' puts (``fleet``: the
    vehicles' too), world_sim's replies and every leaf's liveliness tokens, never a key
    no leaf owns."""
    tokens = [f"{ROOT}/*/alive/*", f"{ROOT}/*/identity/world_sim/**"]
    chunks = (*FORWARDS, *(FLEET_FORWARDS if fleet else ()))
    return [_rule("forward_router", ["put", "delete"], ["ingress"],
                  [f"{ROOT}/*/{chunk}" for chunk in chunks]),
            _rule("forward_router_reply", ["reply"], ["ingress"],
                  [f"{ROOT}/*/world/scenario"]),
            _rule("forward_router_tokens", ["liveliness_token"], ["ingress"], tokens)]


def access_control(identities: Sequence[str] = IDENTITIES, mode: str = "peer",
                   commander: str = "ugv_planner") -> dict[str, object]:
    """Zenoh's ``access_control`` section: deny by default, each identity its own keys.

    Subjects are certificate common names (mTLS), so a process is whoever holds the key
    of its identity. Checks are on ingress, where the subject is the sender (on egress
    it is the receiver): every identity may subscribe and query; only the owners' puts
    (PUBLISHERS; of the COMMANDERS only ``commander`` puts the command key), world_sim's
    replies on ``world/scenario`` and each process's own
    liveliness tokens (``alive/<name>``, world_sim's identity) are let in. An identity
    missing from ``identities`` (or no certificate of the run's CA) gets no link.

    The router's certificate is a subject only of a ``client`` (``mode``), whose one link
    is the router: it may bring in the leaves' keys (FORWARDS), having checked each leaf
    on its own ingress. A peer or the router itself lets nothing in from it, so in a run
    without a router, or dialling the router, that certificate commands nothing.
    """
    everything = [f"{ROOT}/**"]
    leaves = [name for name in identities if name != ROUTER]
    trusted = [*leaves, ROUTER] if mode == "client" and ROUTER in identities else leaves
    rules = [_rule("declare", DECLARATIONS, ["ingress", "egress"], everything),
             _rule("send", ["put", "delete", "reply", "liveliness_token"], ["egress"],
                   everything)]
    subjects: list[dict[str, object]] = [{"id": "everyone", "cert_common_names": trusted}]
    policies: list[dict[str, object]] = [{"rules": ["declare", "send"],
                                          "subjects": ["everyone"]}]
    fleet = any("-" in name for name in leaves)
    for name in trusted:
        owned = _forwarded(fleet) if name == ROUTER else _owned(name, commander, fleet)
        rules += owned
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append({"rules": [r["id"] for r in owned], "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


@dataclass(frozen=True, slots=True)
class Received:
    """One sample handed from a Zenoh callback to the process loop."""

    key: str
    payload: bytes
    receive_ns: int = 0
    """Wall clock (ns) when the callback saw the sample: recorders log it."""
    source: str = ""
    """Zenoh id of the publisher when it declared one (``source_info``), else ''."""


class SharedStep:
    """A process loop's step that a subscriber's thread may also run (:attr:`Inbox.direct`),
    one thread at a time: the loop runs it ``with step.lock``, the subscriber through
    :meth:`attempt`, which never waits and keeps the step's exception for the loop."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.failure: Exception | None = None

    def attempt(self, work: Callable[[], bool]) -> bool:
        """``work()`` when the lock is free; False when it is not or ``work`` raised (kept
        for :meth:`raise_failure`: a subscriber's thread would hide it)."""
        if not self.lock.acquire(blocking=False):
            return False
        try:
            return work()
        except Exception as exc:
            self.failure = exc
            return False
        finally:
            self.lock.release()

    def raise_failure(self) -> None:
        """Raise, on the loop's thread, what a subscriber's attempt raised."""
        if self.failure is not None:
            raise self.failure


class Inbox:
    """A bounded queue fed by subscriber callbacks and drained by the process loop.

    When full, the oldest sample goes (``overflows`` counts them): a flood costs
    counters, never memory beyond ``maxsize`` samples of ``max_payload`` bytes. A payload
    bigger than ``max_payload`` is dropped in the callback before it is copied
    (``oversized``). ``max_payloads`` sets a smaller bound for some keys (MAVLink).
    """

    def __init__(self, maxsize: int = INBOX_SIZE, max_payload: int = MAX_PAYLOAD,
                 max_payloads: dict[str, int] | None = None) -> None:
        self._queue: deque[Received] = deque()
        self._maxsize, self._max_payload = maxsize, max_payload
        self._max_payloads = dict(max_payloads or {})
        self._ready = threading.Condition()
        self._nudged = False
        self.overflows = 0
        self.oversized = 0
        self.on_put: Callable[[], None] | None = None
        """Called after each sample is queued (on the callback's thread): another
        inbox's :meth:`nudge`, so a loop waiting there wakes for this one's samples."""
        self.direct: Callable[[], bool] | None = None
        """Tried after each sample is queued, on the callback's thread, instead of waking
        the loop: True when it did the loop's work itself (under the loop's lock, so the
        frame does not wait for one more thread to wake), False when it could not (the
        loop is then woken, by a nudge)."""

    def callback(self, sample: zenoh.Sample) -> None:
        """Subscriber callback: copy the payload out and return at once."""
        key = str(sample.key_expr)
        if TRACE:
            mark("in " + key.rsplit("/", 1)[-1])
        if len(sample.payload) > self._max_payloads.get(key, self._max_payload):
            with self._ready:
                self.oversized += 1
            return
        info = sample.source_info
        source = str(info.source_id.zid) if info is not None else ""
        self.put(Received(key, sample.payload.to_bytes(), time.time_ns(), source))

    def put(self, item: Received) -> None:
        with self._ready:
            if len(self._queue) >= self._maxsize:
                self._queue.popleft()
                self.overflows += 1
            self._queue.append(item)
            if self.direct is None:
                self._ready.notify()
        if self.direct is not None and not self.direct():
            self.nudge()  # the handler may have drained the queue: wake the loop anyway
        if self.on_put is not None:
            self.on_put()

    def nudge(self) -> None:
        """End a :meth:`get` waiting now (or the next one) early, without a sample."""
        with self._ready:
            self._nudged = True
            self._ready.notify()

    def get(self, timeout: float | None) -> Received | None:
        """The next sample, or None after ``timeout`` seconds or a :meth:`nudge`."""
        with self._ready:
            if not self._ready.wait_for(lambda: bool(self._queue) or self._nudged, timeout):
                return None
            self._nudged = False
            return self._queue.popleft() if self._queue else None

    def wait(self, timeout: float | None) -> bool:
        """Block until a sample waits or a :meth:`nudge` came (which it consumes), at most
        ``timeout`` s; take nothing. False after the timeout."""
        with self._ready:
            woken = self._ready.wait_for(lambda: bool(self._queue) or self._nudged, timeout)
            self._nudged = False
            return woken

    def drain(self) -> list[Received]:
        """Every sample waiting now, oldest first, without blocking."""
        with self._ready:
            items = list(self._queue)
            self._queue.clear()
            return items

    @property
    def dropped(self) -> dict[str, int]:
        """What the bounds cost so far: for the ``counts`` line."""
        return {"inbox_overflows": self.overflows, "oversized": self.oversized}


def take(inbox: Inbox, timeout: float) -> list[Received]:
    """Wait up to ``timeout`` s for a first sample (0: do not wait), then take every
    sample waiting: the drain loop of every process shell."""
    first = inbox.get(timeout) if timeout > 0 else None
    return ([first] if first is not None else []) + inbox.drain()


class Declarations:
    """Zenoh declarations an object holds, undeclared together when its ``with`` block
    ends (or by :meth:`undeclare`): no undeclare() by hand."""

    def __init__(self) -> None:
        self._stack = ExitStack()

    def declare(self, declared: AbstractContextManager[T]) -> T:
        """Hold ``declared`` (a subscriber, publisher, token ...) until undeclare."""
        return self._stack.enter_context(declared)

    def undeclare(self) -> None:
        self._stack.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.undeclare()


class LivelinessWatch(Declarations):
    """Which liveliness tokens under a key expression are alive right now."""

    def __init__(self, session: zenoh.Session, key_expr: str) -> None:
        super().__init__()
        self._alive: set[str] = set()
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self.declare(session.liveliness().declare_subscriber(key_expr, self._on_sample,
                                                             history=True))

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
