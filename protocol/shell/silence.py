"""A quiet real link, said out loud: the warning a user gets instead of a silent wait."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable


class LinkSilence:
    """Warns while a real link has delivered nothing: after ``first`` s, then every ``every`` s.

    A wrong port or a vehicle that sends elsewhere looks exactly like a quiet link, so the
    user is told instead of waiting on a process that silently sees nothing.
    """

    def __init__(self, what: str, log: logging.Logger, first: float = 2.0, every: float = 5.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.what, self.log, self.every, self.clock = what, log, every, clock
        self.opened = clock()
        self._next = self.opened + first
        self.heard_at: float | None = None

    def heard(self) -> None:
        self.heard_at = self.clock()

    def check(self) -> bool:
        """Log the warning when it is due; True while nothing was ever heard."""
        now = self.clock()
        if self.heard_at is None and now >= self._next:
            self.log.warning("%s has delivered nothing for %.0f s: check the URL, the port "
                             "and where the other side sends", self.what, now - self.opened)
            self._next = now + self.every
        return self.heard_at is None
