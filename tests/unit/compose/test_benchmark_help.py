"""Every benchmark answers --help with its options and runs nothing."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = sorted((Path(__file__).resolve().parents[3] / "benchmarks").glob("*.py"))


def test_there_are_benchmarks() -> None:
    assert len(BENCHMARKS) >= 8


@pytest.mark.parametrize("script", BENCHMARKS, ids=lambda p: p.stem)
def test_help_runs_nothing(script: Path) -> None:
    done = subprocess.run([sys.executable, str(script), "--help"], capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage:")
    assert "|---" not in done.stdout  # no result table: the benchmark did not start
    lines = done.stdout.splitlines() + [""]
    undescribed = [line.strip() for line, after in zip(lines, lines[1:], strict=False)
                   if line.startswith("  -") and not re.search(r"\S {2,}\S", line.strip())
                   and not after.startswith(" " * 10)]
    assert undescribed == []
