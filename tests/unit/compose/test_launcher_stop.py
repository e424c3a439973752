"""Stopping the children: one SIGINT each, and a report of a child that lost its counts."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from compose.run.launcher import Child, stop_all

CHILD = """
import signal, sys, time
got = []
signal.signal(signal.SIGINT, lambda *_: got.append(1))
print("ready", flush=True)
while not got:
    time.sleep(0.01)
time.sleep(0.3)  # shutting down: a second SIGINT would arrive now
if sys.argv[1] == "counts":
    print("x counts {'sigints': %d}" % len(got), flush=True)
"""


def start(name: str, mode: str, tmp_path: Path) -> Child:
    log_path = tmp_path / f"{name}.log"
    with log_path.open("wb") as log:
        popen = subprocess.Popen([sys.executable, "-c", CHILD, mode], stdout=log,
                                 stderr=subprocess.STDOUT, start_new_session=True)
    child = Child(name, popen, log_path)
    while "ready" not in child.log():
        assert child.running, child.log()
        time.sleep(0.01)  # polling the log for readiness, not synchronising
    return child


def test_each_child_gets_one_sigint_and_one_without_counts_is_reported(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    planner = start("ugv_planner", "counts", tmp_path)
    observer = start("uav_observer", "silent", tmp_path)
    codes = stop_all([observer, planner])  # reaped in reverse: the planner first
    assert codes == {"ugv_planner": 0, "uav_observer": 0}
    assert "counts {'sigints': 1}" in planner.log()
    err = capsys.readouterr().err
    assert "uav_observer ended (exit 0) without its counts line" in err
    assert "ugv_planner ended" not in err
