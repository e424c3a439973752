"""Realtime mode: a link applied on the sending side, before ``put``.

:class:`LinkShim` stands in for a publisher's ``put``: each payload goes through the
link's :class:`protocol.links.HeldMessages` at the wall time it is sent, is dropped when
the link loses it, and is put, as it was encoded (the sender's stamps stay, so the age a
receiver reads from them is honest), when its arrival time comes. One daemon thread per
link sleeps until the next message is due; the model decides, the thread only waits and
puts. A message due at once (always, on a link without a stage) is put by the sender's
own call, so a scenario without links sends as it would without the shim.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from protocol.links import HeldMessages, held_messages
from protocol.scenario import Scenario

__all__ = ["LinkShim", "shim_put"]

log = logging.getLogger(__name__)

Put = Callable[[bytes], object]


class LinkShim:
    """A ``put`` through a link: held until due, dropped when lost."""

    def __init__(self, name: str, put: Put, held: HeldMessages[bytes],
                 clock: Callable[[], float] = time.monotonic, thread: bool = True) -> None:
        self.name, self._put, self._held, self._clock = name, put, held, clock
        self._cond = threading.Condition()
        self._closed = False
        self._thread: threading.Thread | None = None
        if thread:
            self._thread = threading.Thread(target=self._run, name=f"link-{name}", daemon=True)
            self._thread.start()

    def put(self, payload: bytes) -> None:
        """Send ``payload`` now: it is put when the link delivers it, or never; here and
        now when it (and whatever else) is due already."""
        with self._cond:
            now = self._clock()
            self._held.offer(payload, now, len(payload))
            ready = self._held.due(now)
            self._cond.notify()
        for due in ready:
            self._put(due)

    def put_due(self) -> int:
        """Put every payload due by now; how many (the thread calls this)."""
        with self._cond:
            ready = self._held.due(self._clock())
        for payload in ready:
            self._put(payload)
        return len(ready)

    def _run(self) -> None:
        try:
            while True:
                with self._cond:
                    while not self._closed:
                        due = self._held.next_due()
                        wait = None if due is None else due - self._clock()
                        if wait is not None and wait <= 0:
                            break
                        self._cond.wait(wait)
                    if self._closed:
                        return
                self.put_due()
        except Exception as exc:  # a closed session: the process is ending
            log.warning("link %s: stopped putting held messages: %s", self.name, exc)

    def close(self) -> None:
        """Stop the thread; what is still in flight is not delivered."""
        with self._cond:
            self._closed = True
            self._cond.notify()
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    def summary(self) -> dict[str, int]:
        """``links_<name>_<sent|lost|overflow|delivered|late|reordered>`` so far."""
        with self._cond:
            return {f"links_{self.name}_{k}": v for k, v in self._held.summary().items()}


def shim_put(scenario: Scenario, name: str, put: Put) -> tuple[Put, LinkShim | None]:
    """``put`` through link ``name`` in realtime mode; the plain ``put`` (and None) in
    lockstep, where the link is applied where the frame is consumed."""
    if scenario.timing.mode != "realtime":
        return put, None
    shim = LinkShim(name, put, held_messages(scenario, name))
    return shim.put, shim
