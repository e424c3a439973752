"""The kinds of array a compiled loop is called with, recorded around the loop.

numba types a read-only array apart from a writable one, and a contiguous one apart from a
strided one: each kind a loop is called with is one more loop to compile or load when a
process starts. The tests that pin one kind per loop share this recorder.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

Kinds = dict[str, set[tuple[tuple[object, ...], ...]]]
"""Loop name -> the kinds of its calls: per array argument (dtype, writable[, contiguous])."""


def recording(kinds: Kinds, name: str, loop: Callable[..., Any],
              layout: bool = True) -> Callable[..., Any]:
    """``loop``, adding the kinds of each call's array arguments to ``kinds[name]``
    (with ``layout``, whether each is C-contiguous too)."""
    def call(*args: Any) -> Any:
        kinds.setdefault(name, set()).add(tuple(
            (a.dtype.str, bool(a.flags.writeable))
            + ((bool(a.flags.c_contiguous),) if layout else ())
            for a in args if isinstance(a, np.ndarray)))
        return loop(*args)
    return call
