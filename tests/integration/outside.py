"""An outside Zenoh session beside a run: what the attacks of the security tests share.

A subclass sets what it counts, calls ``super().__init__(conf)`` and writes ``_run``:
the thread runs it from the ``with`` block's entry, and ``stop`` is set at its exit,
when the thread is given 30 s to end.
"""

from __future__ import annotations

import threading
from typing import Self

import zenoh


class OutsideSession:
    """A thread running :meth:`_run` with ``conf`` (the session it opens) while in ``with``."""

    def __init__(self, conf: zenoh.Config) -> None:
        self.conf = conf
        self.stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Self:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self._thread.join(30.0)

    def _run(self) -> None:
        raise NotImplementedError
