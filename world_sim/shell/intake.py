"""What reaches world_sim's autopilot, and the waits of the two timing modes.

Command payloads arrive on ``ugv/mavlink/command`` through an
:class:`~protocol.shell.session.Inbox` (the callback only enqueues) and from the
``--mavlink-out`` links; they are parsed here, in the process loop, and handed to the
:class:`~world_sim.shell.autopilot.Autopilot`, whose answers go back where the message
came from. With a signing key (``world-sim --mavlink-key``) only frames signed with it,
newer than the last of their stream, reach the autopilot; the rest are refused,
counted (``unsigned``, ``bad_signature``, ``replayed``) and logged with a rate limit.
Lockstep waits for the setpoint of frame k; realtime sleeps until the frame
is due and takes the newest setpoint that arrived meanwhile.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from protocol.errors import ProtocolError
from protocol.mavlink import PAYLOAD_MAX, MavlinkParser, MavlinkWriter
from protocol.messages import VelocityCommand
from protocol.shell.session import Inbox, take
from protocol.signing import SignatureCheck, signing_timestamp
from world_sim.shell.autopilot import Autopilot
from world_sim.shell.latency import LatencyLog
from world_sim.shell.mavlink_out import MavlinkOut
from world_sim.shell.telemetry import Telemetry

__all__ = ["COMMAND_INBOX", "CommandIntake"]

COMMAND_INBOX = 1024
"""Command payloads waiting at most (a flood drops the oldest, counted)."""
LINK_POLL = 0.02
"""Seconds between polls of the --mavlink-out links while waiting."""


class CommandIntake:
    """Parses what arrived, lets the autopilot answer, keeps the newest setpoint."""

    def __init__(self, autopilot: Autopilot, links: MavlinkOut, telemetry: Telemetry,
                 counts: dict[str, int], log: logging.Logger) -> None:
        self.autopilot, self.links, self.telemetry = autopilot, links, telemetry
        self.counts, self.log = counts, log
        self.inbox = Inbox(COMMAND_INBOX, PAYLOAD_MAX)
        self.parser = MavlinkParser()
        self.latency = LatencyLog()
        self.latest: VelocityCommand | None = None
        """The newest setpoint accepted (telemetry echoes it)."""
        self.signatures: SignatureCheck | None = None
        """Set (:meth:`require_signing`): only frames signed with the run's key are obeyed."""

    def require_signing(self, key: bytes) -> None:
        """Obey only frames signed with ``key``, on Zenoh and on every --mavlink-out link."""
        self.signatures = SignatureCheck(key)
        for kind in ("unsigned", "bad_signature", "replayed"):
            self.counts.setdefault(kind, 0)

    def _signed(self, msg: Any) -> bool:
        """Whether ``msg`` passes the signature check (always, without a key)."""
        if self.signatures is None:
            return True
        refusal = self.signatures.refusal(msg, signing_timestamp(time.time()))
        if refusal is None:
            return True
        self.autopilot.refusals.refuse(refusal.kind, refusal.why, f"refused {refusal.kind} frame")
        return False

    def poll(self, timeout: float) -> list[VelocityCommand]:
        """Parse waiting command payloads and link messages; return accepted setpoints."""
        if self.links:
            timeout = min(timeout, LINK_POLL)
        setpoints = []
        for item in take(self.inbox, timeout):
            try:
                messages = self.parser.parse(item.payload)
            except ProtocolError as exc:
                self.counts["dropped"] += 1
                self.log.warning("dropped command payload: %s", exc)
                continue
            setpoints += [self.autopilot.handle(msg, self._zenoh_reply) for msg in messages
                          if self._signed(msg)]
        setpoints += [self.autopilot.handle(msg, reply) for msg, reply in self.links.receive()
                      if self._signed(msg)]
        accepted = [c for c in setpoints if c is not None]
        for command in accepted:
            self.latest = command
            self.latency.answered(command.tick)
        return accepted

    def await_setpoint(self, tick: int, timeout: float, planner_alive: Callable[[], bool],
                       stop: threading.Event) -> VelocityCommand | None:
        """Lockstep: the setpoint for ``tick``, or None after ``timeout`` / planner loss."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not stop.is_set():
            for command in self.poll(LINK_POLL):
                if command.tick == tick:
                    return command
            if not planner_alive():
                return None
        self.counts["lockstep_timeouts"] += 1
        self.log.warning("no setpoint for tick %d within %.1f s", tick, timeout)
        return None

    def await_deadline(self, deadline: float, stop: threading.Event) -> VelocityCommand | None:
        """Realtime: sleep until the frame is due; the newest setpoint that arrived meanwhile."""
        newest = None
        while (remaining := deadline - time.monotonic()) > 0 and not stop.is_set():
            for command in self.poll(remaining):
                newest = command
        for command in self.poll(0.0):
            newest = command
        return newest

    def _zenoh_reply(self, system: int, build: Callable[[MavlinkWriter], bytes]) -> None:
        """Replies to Zenoh commands go on the UGV's telemetry key (only it is addressed)."""
        if system == self.autopilot.system:
            self.telemetry.reply(build)
