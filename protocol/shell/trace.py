"""Opt-in timing marks of a lockstep frame's steps, for ``benchmarks/frame_trace.py``.

Off unless the environment variable ``COSIM_TRACE`` names a folder: then every process
keeps ``(tick, stage, perf_counter_ns)`` marks in memory and writes them to
``COSIM_TRACE/<process>.json`` when it ends. ``perf_counter`` is CLOCK_MONOTONIC, one
clock for every process of the host, so one frame's marks line up across processes.
Callers guard each mark with ``if TRACE:`` (a global's truth test when off: nothing
else runs, nothing is kept, nothing changes).

A mark without a tick waits in :data:`_pending` until :func:`frame` gives it the tick
of the frame it belonged to (a subscriber callback does not know the frame yet).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

__all__ = ["TRACE", "dump", "frame", "mark"]

FOLDER = os.environ.get("COSIM_TRACE") or None
TRACE = FOLDER is not None
"""Marks are kept (``COSIM_TRACE`` is set)."""
_marks: list[tuple[int, str, int]] = []
_pending: list[tuple[str, int]] = []


def mark(stage: str, tick: int | None = None) -> None:
    """``stage`` happened now, in frame ``tick`` (None: the next :func:`frame`'s)."""
    ns = time.perf_counter_ns()
    if tick is None:
        _pending.append((stage, ns))
    else:
        _marks.append((tick, stage, ns))


def frame(tick: int) -> None:
    """The marks made without a tick since the last call belong to frame ``tick``."""
    pending = list(_pending)
    del _pending[:len(pending)]  # a callback's thread may append meanwhile
    _marks.extend((tick, stage, ns) for stage, ns in pending)


def dump(process: str) -> None:
    """Write the marks to ``COSIM_TRACE/<process>.json`` (nothing when tracing is off)."""
    if FOLDER is None:
        return
    Path(FOLDER).mkdir(parents=True, exist_ok=True)
    (Path(FOLDER) / f"{process}.json").write_text(json.dumps(_marks))
