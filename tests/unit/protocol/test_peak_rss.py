"""A process reports its own peak memory, not the high-water mark of the parent it was
forked from (the integration tests bound each process's peak RSS)."""

from __future__ import annotations

import subprocess
import sys

from protocol.shell.process import peak_rss_mib

PARENT_MIB = 300


def test_a_forked_child_reports_its_own_peak_not_its_parents() -> None:
    ballast = bytearray(PARENT_MIB * 1024 * 1024)
    ballast[::4096] = b"x" * len(ballast[::4096])  # touch every page: resident
    assert peak_rss_mib() >= PARENT_MIB
    # a preexec_fn makes subprocess fork (not vfork), as the launcher's children are
    out = subprocess.run([sys.executable, "-c", "from protocol.shell.process import "
                          "peak_rss_mib; print(peak_rss_mib())"], capture_output=True,
                         text=True, check=True, preexec_fn=lambda: None).stdout  # noqa: PLW1509
    del ballast
    assert int(out) < PARENT_MIB // 2
