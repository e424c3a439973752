"""What the components' numba loops share (uav_observer/kalman_loops.py,
ugv_planner/sampling_loops.py): how a loop is compiled, and the fused multiply-add that
lets a loop sum as numpy does, rounded once.

numba is optional (the ``fast`` extra): without it ``compile_loop`` hands the function
back unchanged and says so, and ``fma`` is ``fma_exact``, so every loop still runs, as
plain Python, to the same bits.

numba checks a cached loop against its own file only, so a loop compiled with ``fma``
keeps the old ``fma`` after this file changes: delete the loop modules' cached
``*.nbi``/``*.nbc`` (their ``__pycache__``, or ``NUMBA_CACHE_DIR``) when editing it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from fractions import Fraction
from typing import Any, TypeVar, cast

__all__ = ["compile_loop", "fma_exact", "lazy_loop"]  # and fma, made on first use

F = TypeVar("F", bound=Callable[..., Any])


def compile_loop(func: F) -> tuple[F, bool]:
    """``func`` compiled (cached on disk when its folder is writable) and True, or ``func``
    itself and False when numba is not installed."""
    try:
        import numba
    except ImportError:
        return func, False
    try:
        return cast(F, numba.njit(cache=True, fastmath=False, nogil=True)(func)), True
    except RuntimeError:  # no writable cache folder: compile in every process instead
        return cast(F, numba.njit(cache=False, fastmath=False, nogil=True)(func)), True


def lazy_loop(func: F) -> Callable[[], tuple[F, bool]]:
    """``compile_loop(func)`` made on the first call and kept: a module defines its loop
    without importing numba (and the scipy numba loads) until a frame needs it, so a
    process's ``--help`` and start stay light."""
    return functools.cache(lambda: compile_loop(func))


def fma_exact(a: float, b: float, c: float) -> float:
    """a b + c rounded once, as an FMA unit computes it (exact rationals, for Python)."""
    exact = Fraction(a) * Fraction(b) + Fraction(c)
    if exact == 0 and (a == 0.0 or b == 0.0) and c == 0.0:
        return a * b + c  # a sum of zeros: -0 only when both are -0
    return float(exact)  # an exact zero from nonzero terms is +0


def _fma_factory() -> Callable[[float, float, float], float]:
    """The hardware's fused multiply-add, compiled (also callable from Python)."""
    try:
        import numba
        from numba.extending import intrinsic
    except ImportError:
        return fma_exact

    @intrinsic
    def fused(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
        sig = numba.types.float64(numba.types.float64, numba.types.float64,
                                  numba.types.float64)
        return sig, lambda context, builder, signature, args: builder.fma(*args)

    def fma(a: float, b: float, c: float) -> float:
        out: float = fused(a, b, c)  # type: ignore[call-arg]
        return out

    return compile_loop(fma)[0]


_fma = functools.cache(_fma_factory)


def __getattr__(name: str) -> Any:
    """``fma``, made on first use: it imports numba (and the scipy numba loads), which
    only the modules holding compiled loops need."""
    if name == "fma":
        return _fma()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
