"""Refused input, counted and logged with a rate limit.

A sender that floods world_sim with bad commands must not flood its log too: each kind
of refusal is counted under its own key of the process's counts (``refused_commands``,
``rejected_setpoints``, ..., in the final counts line) and logged the first time, then
at most once every ``every`` wall seconds with the count so far. The wall clock only
paces the log; nothing the simulation computes reads it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

__all__ = ["Refusals"]


class Refusals:
    """Counts refusals into ``counts`` and logs them, one line per kind per ``every`` s."""

    def __init__(self, log: logging.Logger, counts: dict[str, int], every: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.log, self.counts, self.every, self.clock = log, counts, every, clock
        self._next: dict[str, float] = {}

    def refuse(self, kind: str, why: str, what: str = "") -> bool:
        """Count a refusal under the key ``kind``; log ``what`` (default: the key in
        words) and ``why`` when due (True then)."""
        seen = self.counts[kind] = self.counts.get(kind, 0) + 1
        now = self.clock()
        if seen > 1 and now < self._next.get(kind, -float("inf")):
            return False
        self._next[kind] = now + self.every
        self.log.warning("%s (%d so far): %s", what or kind.replace("_", " "), seen, why)
        return True
