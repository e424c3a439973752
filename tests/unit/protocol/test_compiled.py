"""The numba helpers the components' loops share: the hardware FMA and its exact Python
twin agree to the bit (signed zeros included), and without numba every helper falls
back to plain Python."""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import pytest

from protocol import compiled
from protocol.compiled import compile_loop, fma, fma_exact

SIGNED_ZEROS = [(a, b, c) for a in (0.0, -0.0, 1.0, -1.0) for b in (0.0, -0.0, 2.0, -2.0)
                for c in (0.0, -0.0) if a == 0.0 or b == 0.0]


def _bytes(x: float) -> bytes:
    return np.float64(x).tobytes()


@pytest.mark.parametrize(("a", "b", "c"), [*SIGNED_ZEROS, (2.0, 3.0, -6.0), (-2.0, 3.0, 6.0)])
def test_fma_exact_keeps_ieee_signed_zeros(a: float, b: float, c: float) -> None:
    # a b is exact here, so numpy's a * b + c is rounded once too: -0 only for -0 + -0,
    # +0 for an exact cancellation of nonzero terms
    assert _bytes(fma_exact(a, b, c)) == _bytes(float(np.float64(a) * b + c))


def test_fma_exact_rounds_once() -> None:
    assert fma_exact(1.0 + 2**-30, 1.0 - 2**-30, -1.0) == -(2.0**-60)  # a b - 1 unrounded
    assert (1.0 + 2**-30) * (1.0 - 2**-30) - 1.0 == 0.0  # where two roundings lose it


def test_the_compiled_fma_is_the_hardwares_and_matches_fma_exact() -> None:
    pytest.importorskip("numba")
    assert fma is not fma_exact
    rng = np.random.default_rng(5)
    for a, b, c in rng.normal(size=(300, 3)).tolist():
        assert fma(a, b, c) == fma_exact(a, b, c)
    assert fma(1.0 + 2**-30, 1.0 - 2**-30, -1.0) == -(2.0**-60)
    for a, b, c in SIGNED_ZEROS:
        assert _bytes(fma(a, b, c)) == _bytes(fma_exact(a, b, c))


def test_without_numba_the_loop_and_the_fma_are_plain_python(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "numba", None)  # ``import numba`` raises ImportError

    def loop(x: float) -> float:
        return 2.0 * x

    same: Any
    same, is_compiled = compile_loop(loop)
    assert same is loop
    assert not is_compiled
    assert compiled._fma_factory() is fma_exact
