"""The end of the world_sim a process serves: uav_observer and ugv_planner exit with it.

A process started on its own (``uav-observer``, ``ugv-planner``) has no launcher to stop
it, so it watches world_sim itself: the final event on ``world/events`` (collision, goal
reached, timeout) ends it :data:`FINAL_LINGER` s later (time for its failsafe to act and
say so) with the episode's exit status; world_sim's liveliness
token going away after it was seen, with no final event, ends it with
:data:`ExitCode.PEER_UNAVAILABLE` once the token has stayed away for
:data:`VANISH_GRACE` seconds. The grace is there because a token also drops while
world_sim is merely stalled (a stopped process, a link that lost its lease) and comes back
when it resumes; only a world_sim that stays gone has ended. Under ``cosim up`` (the
launcher's PARENT_ENV set) the watch stays off: the launcher stops its processes itself.
"""

from __future__ import annotations

import logging
import os
import threading

import zenoh

from protocol.codec import decode
from protocol.errors import OUTCOME_EXIT, ExitCode, ProtocolError
from protocol.keys import RunKeys
from protocol.messages import EventKind, WorldEvent
from protocol.shell.process import PARENT_ENV
from protocol.shell.session import Declarations

__all__ = ["FINAL_EVENTS", "FINAL_LINGER", "VANISH_GRACE", "WorldEnd"]

FINAL_LINGER = 5.0
"""Seconds a process lives on after the final event (its failsafe's last words)."""
VANISH_GRACE = 5.0
"""Seconds world_sim's token must stay away before the process takes it as gone."""
FINAL_EVENTS = {EventKind.GOAL_REACHED: OUTCOME_EXIT["success"],
                EventKind.COLLISION: OUTCOME_EXIT["collision"],
                EventKind.TIMEOUT: OUTCOME_EXIT["timeout"]}
"""The events that end an episode, and the exit status of each."""

log = logging.getLogger(__name__)


class WorldEnd(Declarations):
    """Sets ``stop`` when the world_sim of ``keys``' run has ended; :attr:`status` then
    says how (None while it has not)."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, stop: threading.Event,
                 grace: float = VANISH_GRACE) -> None:
        super().__init__()
        self._session, self._key, self._stop, self._grace = (
            session, keys.alive("world_sim"), stop, grace)
        self._lock = threading.Lock()
        self._seen = False
        self._timer: threading.Timer | None = None
        """Runs out VANISH_GRACE after world_sim's token went away."""
        self._final: threading.Timer | None = None
        """Runs out FINAL_LINGER after the final event."""
        self.status: int | None = None
        """The episode's exit status, PEER_UNAVAILABLE when world_sim vanished without one."""
        if PARENT_ENV in os.environ:
            return
        self.declare(session.declare_subscriber(keys.world_events, self._on_event))
        self.declare(session.liveliness().declare_subscriber(self._key, self._on_token,
                                                             history=True))

    def undeclare(self) -> None:
        with self._lock:
            for timer in (self._timer, self._final):
                if timer is not None:
                    timer.cancel()
        super().undeclare()

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            event = decode(sample.payload.to_bytes(), WorldEvent)
        except ProtocolError as exc:
            log.debug("world/events: not an event: %s", exc)
            return
        status = FINAL_EVENTS.get(event.kind)
        if status is not None:
            why = f"world_sim's episode ended ({event.kind} at t={event.t:.1f} s)"
            with self._lock:
                if self._final is None:
                    self._final = threading.Timer(FINAL_LINGER, self._end, (int(status), why))
                    self._final.daemon = True
                    self._final.start()

    def _on_token(self, sample: zenoh.Sample) -> None:
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._seen = True
                if self._timer is not None:
                    self._timer.cancel()
                    self._timer = None
            elif self._seen and self._timer is None and self._final is None:
                # a callback must not block: the grace runs on a timer's thread
                self._timer = threading.Timer(self._grace, self._vanished)
                self._timer.daemon = True
                self._timer.start()

    def _vanished(self) -> None:
        """On the timer's thread: world_sim's token stayed away the whole grace."""
        try:
            replies = list(self._session.liveliness().get(self._key, timeout=1.0))
        except zenoh.ZError:  # the session closed meanwhile: the process is ending anyway
            return
        if any(reply.ok is not None for reply in replies):
            with self._lock:
                self._timer = None
            return
        self._end(int(ExitCode.PEER_UNAVAILABLE),
                  f"world_sim left without a final event (its token has been gone "
                  f"{self._grace:g} s)")

    def _end(self, status: int, why: str) -> None:
        with self._lock:
            if self.status is not None:
                return
            self.status = status
        log.info("%s: exiting with status %d", why, status)
        self._stop.set()
