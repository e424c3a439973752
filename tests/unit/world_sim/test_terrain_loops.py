"""The terrain loops are built without touching the module: its ``point_loops`` stays the
Python function, a second process loads the compiled loops from numba's cache, and
without numba the same loops run as plain Python."""

from __future__ import annotations

import os
import subprocess
import sys
import types
from pathlib import Path

import pytest

from world_sim import terrain_loops

ROOT = Path(__file__).resolve().parents[3]
SQUARE = """
import numpy as np
from world_sim import terrain_loops
lo, hi = np.array([[4.0, 4.0]]), np.array([[6.0, 6.0]])
a = np.array([[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]])
square = (lo, hi, a, np.roll(a, -1, axis=0), np.array([0, 4]), np.array([0.0]),
          np.array([True]), 0.5, 1e-9)
state = terrain_loops.classify(np.array([[1.0, 1.0], [5.0, 5.0]]), *square)
bisect = terrain_loops.bisect_compiled(0.0, np.zeros(2), np.ones(2), np.zeros(2), 0.0, 5.0,
                                       30, 10.0, 10.0, *square, np.empty(1, dtype=np.int64))
print(terrain_loops.compiled(), state.tolist(), bisect[2:])
"""
CACHE_HITS = SQUARE + """
loops = terrain_loops._loops()
print(*(sum(f.stats.cache_misses.values()) for f in (loops.classify, loops.bisect)))
"""
WITHOUT_NUMBA = 'import sys\nsys.modules["numba"] = None\n' + SQUARE


def _run(script: str, **env: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, check=False, env={**os.environ, **env})
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


def test_compiling_the_loops_leaves_the_modules_point_loop_the_python_function() -> None:
    pytest.importorskip("numba")
    assert terrain_loops.compiled()
    assert isinstance(terrain_loops.point_loops, types.FunctionType)


def test_a_second_process_loads_both_compiled_loops_from_the_cache(tmp_path: Path) -> None:
    pytest.importorskip("numba")
    first = _run(CACHE_HITS, NUMBA_CACHE_DIR=str(tmp_path))
    second = _run(CACHE_HITS, NUMBA_CACHE_DIR=str(tmp_path))
    assert first[0] == second[0] == "True [0, 1] (30, 0)"
    assert first[1] == "1 1"  # compiled here, once each
    assert second[1] == "0 0"  # loaded: nothing compiled again


def test_without_numba_the_loops_run_as_python_with_the_same_answers() -> None:
    assert _run(WITHOUT_NUMBA) == ["False [0, 1] (30, 0)"]
