"""What every process shell shares: its flags, signals, logging and the scenario fetch.

A shell parses transport and run identity only (docs/style.md, Config); everything about the
episode comes from the scenario, which world_sim serves on ``world/scenario`` so that one
file is the single source of truth for every process.
"""

from __future__ import annotations

import argparse
import ctypes
import logging
import os
import resource
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import FrameType
from typing import TypeVar

import msgpack
import zenoh

from protocol.errors import CosimError, ExitCode, PeerUnavailable, ProtocolError, ScenarioError
from protocol.keys import RunKeys
from protocol.overrides import apply_overrides, refuse_on_fetched
from protocol.scenario import Scenario, from_dict, load_scenario
from protocol.shell import trace
from protocol.shell.identity import IdentityWatch, check_digest
from protocol.shell.session import (
    COMMANDERS,
    DEFAULT_ENDPOINT,
    TransportOptions,
    check_endpoint,
    open_session,
    zenoh_error,
)

__all__ = [
    "Process",
    "argument_type",
    "bad_link_url",
    "Stopped",
    "add_common_arguments",
    "die_with_parent",
    "fetch_scenario",
    "install_stop_handlers",
    "open_session",
    "peak_rss_mib",
    "resolve_scenario",
    "run_logged",
    "run_process",
    "setup_logging",
    "transport_options",
    "zenoh_error",
]

log = logging.getLogger(__name__)
T = TypeVar("T")


def add_common_arguments(parser: argparse.ArgumentParser, listens: bool = False) -> None:
    """Flags of every process: scenario, run identity, transport, mode, logging."""
    parser.add_argument("--scenario", metavar="TOML",
                        help="scenario file; without it the scenario is fetched from "
                             "world_sim's world/scenario queryable")
    parser.add_argument("--run", default="default",
                        help="run name: every key lives under cosim/<run>/ (default: %(default)s)")
    parser.add_argument("--seed", type=int,
                        help="override the --scenario file's seed")
    parser.add_argument("--mode", choices=["lockstep", "realtime"],
                        help="override the --scenario file's timing.mode")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a field of the --scenario file, e.g. --set "
                             "obstacles.count=8 (repeatable; as cosim run --set)")
    parser.add_argument("--zenoh-config", metavar="JSON5",
                        help="a Zenoh JSON5 config file; replaces --zenoh-mode/--listen/--connect")
    parser.add_argument("--zenoh-mode", default="peer", choices=["peer", "client"],
                        help="Zenoh session mode (default: %(default)s)")
    default_listen = [DEFAULT_ENDPOINT] if listens else ["tcp/127.0.0.1:0"]
    default_connect = [] if listens else [DEFAULT_ENDPOINT]
    parser.add_argument("--listen", action="append", metavar="ENDPOINT",
                        help=f"Zenoh listen endpoint, repeatable (default: {default_listen})")
    parser.add_argument("--connect", action="append", metavar="ENDPOINT",
                        help=f"Zenoh connect endpoint, repeatable (default: {default_connect})")
    parser.set_defaults(zenoh_default_listen=default_listen, zenoh_default_connect=default_connect)
    parser.add_argument("--zenoh-lowlatency", action="store_true",
                        help="Zenoh's lowlatency transport (QoS off): less latency per "
                             "sample, but no payload above 48 KiB (about 180 tracks); "
                             "cosim up picks it for worlds of up to 100 obstacles")
    parser.add_argument("--secure", metavar="DIR",
                        help="TLS with mutual auth and the run's ACL, with this process's "
                             "certificate from DIR (`cosim certs DIR`); endpoints default "
                             "to tls/ instead of tcp/ (docs/security.md)")
    parser.add_argument("--commander", default=COMMANDERS[0], choices=COMMANDERS,
                        help="who commands the UGV: under --secure the run's ACL lets only "
                             "it put ugv/mavlink/command, and a lockstep world_sim waits for "
                             "its setpoints (cosim up --commander ros2 passes ros2_bridge; "
                             "default: %(default)s)")
    parser.add_argument("--log-level", default="INFO",
                        choices=["DEBUG", "INFO", "WARNING", "ERROR"],
                        help="logging threshold (default: %(default)s)")


def argument_type(parse: Callable[[str], T]) -> Callable[[str], T]:
    """An argparse ``type=`` from a parser that raises ValueError: the message, no trace."""
    def convert(text: str) -> T:
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return convert


def bad_link_url(name: str, level: str, flag: str, urls: str | Sequence[str] | None) -> bool:
    """Log one line and return True when a MAVLink link URL of ``flag`` (one, several or
    None) is malformed: checked before Zenoh, so a typo is refused at once."""
    from protocol.mavlink import check_link_url  # pymavlink: only for processes with links

    for url in [urls] if isinstance(urls, str) else urls or []:
        try:
            check_link_url(url)
        except ProtocolError as exc:
            setup_logging(name, level).error("%s %s", flag, exc)
            return True
    return False


def transport_options(args: argparse.Namespace, identity: str) -> TransportOptions:
    """The transport the flags ask for; ``identity`` names the certificate under --secure."""
    def default(endpoints: list[str]) -> list[str]:
        return [_tls(e) for e in endpoints] if args.secure else endpoints

    listen = args.listen if args.listen is not None else default(args.zenoh_default_listen)
    connect = args.connect if args.connect is not None else default(args.zenoh_default_connect)
    if args.zenoh_mode == "client":
        listen = []
    for endpoint in (*listen, *connect):
        check_endpoint(endpoint)
    return TransportOptions(args.zenoh_config, args.zenoh_mode, tuple(listen), tuple(connect),
                            args.secure, identity,
                            lowlatency=bool(getattr(args, "zenoh_lowlatency", False)),
                            commander=str(getattr(args, "commander", COMMANDERS[0])))


def _tls(endpoint: str) -> str:
    return "tls/" + endpoint.removeprefix("tcp/")


def setup_logging(name: str, level: str) -> logging.Logger:
    """One line per event: time, process, level, message."""
    logging.basicConfig(level=level,
                        format=f"%(asctime)s {name} %(levelname)s %(message)s")
    return logging.getLogger(name)


PARENT_ENV = "COSIM_PARENT_PID"
"""Set by the launcher: the child asks the kernel for SIGTERM when that process dies."""
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Exit with the launcher, even when it is SIGKILLed (Linux PR_SET_PDEATHSIG).

    Only when ``COSIM_PARENT_PID`` names the parent; a launcher that died before this call
    (the race PR_SET_PDEATHSIG cannot see) makes the process exit at once.
    """
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != int(parent):
        raise SystemExit(ExitCode.STOPPED)


def peak_rss_mib() -> int:
    """This process's peak resident memory (MiB): logged with the counts at exit.

    Linux's VmHWM, which exec resets: ``ru_maxrss`` keeps the high-water mark of the
    forked parent's image, so a child of a large launcher (or of a long test session)
    would report its parent's memory as its own."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) // 1024
    except (OSError, ValueError, IndexError):
        pass
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) // 1024


def install_stop_handlers() -> threading.Event:
    """An event set by SIGINT or SIGTERM, so the loop can exit and undeclare cleanly."""
    stop = threading.Event()

    def handler(signum: int, _frame: FrameType | None) -> None:
        log.info("received %s, stopping", signal.Signals(signum).name)
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def fetch_scenario(session: zenoh.Session, keys: RunKeys, stop: threading.Event,
                   timeout: float = 30.0) -> Scenario:
    """Ask world_sim's ``world/scenario`` queryable until it answers (or ``timeout``)."""
    deadline = time.monotonic() + timeout
    while not stop.is_set() and time.monotonic() < deadline:
        for reply in session.get(keys.world_scenario, timeout=1.0):
            if reply.ok is None:
                continue
            try:
                data = msgpack.unpackb(reply.ok.payload.to_bytes(), raw=False)
                return from_dict(data)
            except (ValueError, msgpack.UnpackException) as exc:
                raise ScenarioError(f"{keys.world_scenario}: unreadable reply: {exc}") from None
        stop.wait(0.2)
    if stop.is_set():
        raise Stopped("stopped while waiting for the scenario")
    raise PeerUnavailable(f"no scenario on {keys.world_scenario} after {timeout:.0f} s: is "
                          "world_sim running with the same --run and reachable endpoints?")


def resolve_scenario(args: argparse.Namespace, session: zenoh.Session, keys: RunKeys,
                     stop: threading.Event) -> Scenario:
    """The ``--scenario`` file with --set/--seed/--mode applied, or world_sim's scenario
    fetched as it is (overrides without --scenario are refused: world_sim decides)."""
    if args.scenario is None:
        return fetch_scenario(session, keys, stop)
    return apply_overrides(load_scenario(args.scenario), args.set, args.seed, args.mode)


@dataclass(frozen=True, slots=True)
class Process:
    """What a process body gets: its open session, the scenario in force, its run keys."""

    session: zenoh.Session
    scenario: Scenario
    keys: RunKeys
    stop: threading.Event
    log: logging.Logger


class Stopped(CosimError):
    """SIGINT or SIGTERM arrived before the process got going."""



IDENTITY_WAIT = 3.0
"""Seconds a process with its own --scenario waits to see world_sim's identity token."""


def _check_world_scenario(session: zenoh.Session, keys: RunKeys, scenario: Scenario) -> None:
    """Raise (exit 2) when world_sim serves another scenario than this ``--scenario``."""
    with IdentityWatch(session, keys) as watch:
        reason = check_digest(watch, scenario, IDENTITY_WAIT)
    if reason is not None:
        raise CosimError(reason)


def run_logged(name: str, args: argparse.Namespace,
               run: Callable[[argparse.Namespace], int]) -> int:
    """A helper process that manages its own session (recorder, view): log, run, and map
    its errors to exit statuses as :func:`run_process` does (overrides without
    ``--scenario`` refused too)."""
    log = setup_logging(name, args.log_level)

    def life() -> int:
        if args.scenario is None:
            refuse_on_fetched(args.set, args.seed, args.mode)
        return run(args)

    return _exit_status(log, life)


def run_process(name: str, args: argparse.Namespace, body: Callable[[Process], int]) -> int:
    """The life of every process: log, trap signals, open Zenoh, get the scenario, run.

    The session is closed whatever happens, which undeclares what the body declared.
    """
    log = setup_logging(name, args.log_level)
    stop = install_stop_handlers()
    die_with_parent()

    def life() -> int:
        keys = RunKeys(args.run)
        if args.scenario is None:
            refuse_on_fetched(args.set, args.seed, args.mode)
        options = transport_options(args, name)
        with open_session(options) as session:
            log.info("zenoh %s: %s", options.mode, options.config_file or
                     f"listening on {list(options.listen)}, connecting to "
                     f"{list(options.connect)}")
            scenario = resolve_scenario(args, session, keys, stop)
            if name != "world_sim":  # its own file (and overrides), or the fetched one
                _check_world_scenario(session, keys, scenario)
            return body(Process(session, scenario, keys, stop, log))

    status = _exit_status(log, life)
    trace.dump(name)  # COSIM_TRACE only
    return status


def _exit_status(log: logging.Logger, run: Callable[[], int]) -> int:
    """``run()``, its expected errors as one logged line and an exit status: bad input (a
    bad ``--run``, scenario or endpoint, a port in use) 2, a missing peer 5, a signal
    before the start 130."""
    try:
        return run()
    except Stopped:
        return ExitCode.STOPPED
    except PeerUnavailable as exc:
        log.error("%s", exc)
        return ExitCode.PEER_UNAVAILABLE
    except CosimError as exc:
        log.error("%s", exc)
        return ExitCode.BAD_INPUT
