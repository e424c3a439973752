"""``cosim up rover-fused`` as a user runs it: the robot's own perception is a process.

The shipped scenario fuses the drone's late tracks with the rover's 4 m sensor; ``cosim
up`` starts the robot's observer (``uav-observer --platform ugv``) beside the drone's,
under ``--secure`` with its own identity, and the run ends as its in-process twin does,
with the robot observer's counts line.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from compose.run.inprocess import run_episode
from compose.run.shipped import load_named
from protocol.errors import OUTCOME_EXIT

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]


def test_cosim_up_runs_the_fused_robot_as_processes(
        tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    twin = run_episode(load_named("rover-fused"))
    logs = tmp_path / "logs"
    show_logs(logs)

    done = subprocess.run(
        [sys.executable, "-m", "compose", "up", "rover-fused", "--quiet", "--secure",
         "--log-dir", str(logs)], cwd=ROOT, stdin=subprocess.DEVNULL,
        capture_output=True, text=True, timeout=240, check=False)

    assert done.returncode == OUTCOME_EXIT[twin.outcome], done.stdout + done.stderr
    robot_log = (logs / "ugv_observer.log").read_text()
    assert " counts {" in robot_log.splitlines()[-1]
    robot = log_counts(robot_log)
    assert robot["track_lists"] >= twin.ticks
    assert robot["drone_lists"] >= twin.ticks  # fused: the drone's list of every frame
    assert robot["dropped"] == robot["repeated_truths"] == 0
    planner = log_counts((logs / "ugv_planner.log").read_text())
    assert planner["tracks"] >= twin.ticks
    assert planner["foreign_tracks"] == 0
