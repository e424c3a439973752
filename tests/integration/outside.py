"""An outside sender beside a run: the with-block thread the attack tests share.

A subclass sets what it sends with and counts, calls ``super().__init__()`` and writes
``_run``: the thread runs it from the ``with`` block's entry; at the exit ``stop`` is set
and the thread is given 30 s to end.
"""

from __future__ import annotations

import threading
from typing import Self


class OutsideSession:
    """A daemon thread running :meth:`_run` while in ``with``, until ``stop`` is set."""

    def __init__(self) -> None:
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
