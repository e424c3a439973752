"""``cosim up`` as a user runs it: signals leave no process behind, a lost recorder fails it.

Each test starts the real CLI (``python -m compose up ...``) on a long realtime mission
and finds the run's processes as the launcher's children in ``/proc``. Readiness is
world_sim's "starting" log line (the launcher picks its own port, so the test cannot
join the run), waited on with a deadline.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from compose.run.toml_out import scenario_to_toml
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
LONG = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"), {
    "obstacles.count": 0, "map.width": 60.0, "ugv.start": [0.0, 5.0],
    "waypoints": [[55.0, 5.0]], "timing.mode": "realtime"})
"""A 27 s realtime leg: far from over when the test strikes."""
DEADLINE = 60.0
WHOLE_CHUNKS = 12_000
"""MCAP size (bytes) once a compressed chunk or two is on disk (the header is ~2 kB)."""
GONE_WITHIN = 3.0
"""Seconds after the signal by which no process of the run may be alive (the issue's bound)."""


def children_of(pid: int) -> dict[int, str]:
    """PID -> command line of the live processes whose parent is ``pid``."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found[int(entry.name)] = cmdline
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for its reaper counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


class Up:
    """A ``cosim up`` process and the run's children once they are all started."""

    def __init__(self, tmp_path: Path, extra: list[str]) -> None:
        scenario = tmp_path / "long.toml"
        scenario.write_text(scenario_to_toml(LONG))
        self.logs = tmp_path / "logs"
        self.out = tmp_path / "up.out"
        with self.out.open("wb") as out:
            self.popen = subprocess.Popen(
                [sys.executable, "-m", "compose", "up", str(scenario), "--quiet",
                 "--log-dir", str(self.logs), *extra],
                cwd=ROOT, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT)

    def wait_started(self, count: int) -> dict[int, str]:
        """The ``count`` children once world_sim logged its first frame."""
        deadline = time.monotonic() + DEADLINE
        world = self.logs / "world_sim.log"
        while True:
            kids = children_of(self.popen.pid)
            if len(kids) == count and world.exists() and " starting " in world.read_text():
                return kids
            assert self.popen.poll() is None, self.output()
            assert time.monotonic() < deadline, f"not started: {kids}\n{self.output()}"
            time.sleep(0.05)

    def output(self) -> str:
        return self.out.read_text(errors="replace")

    def close(self) -> None:
        if self.popen.poll() is None:
            self.popen.kill()
            self.popen.wait()


@pytest.fixture
def cosim_up(tmp_path: Path, show_logs: Callable[[Path], None]
             ) -> Iterator[Callable[[list[str]], Up]]:
    started: list[Up] = []

    def start(extra: list[str]) -> Up:
        started.append(Up(tmp_path, extra))
        show_logs(tmp_path / "logs")
        return started[-1]

    yield start
    for each in started:
        each.close()


def wait_gone(pids: list[int], within: float) -> list[int]:
    """The PIDs still alive ``within`` s from now (polled, so usually sooner)."""
    deadline = time.monotonic() + within
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_signal_to_cosim_up_leaves_no_process_alive(
        sig: signal.Signals, cosim_up: Callable[[list[str]], Up], tmp_path: Path) -> None:
    up = cosim_up(["--record", str(tmp_path / "run.mcap")])
    kids = up.wait_started(4)
    assert sorted(c.split(" -m ")[1].split()[0] for c in kids.values()) == [
        "compose.record.recorder", "uav_observer.process", "ugv_planner.process",
        "world_sim.process"]

    os.kill(up.popen.pid, sig)
    left = wait_gone([up.popen.pid, *kids], GONE_WITHIN)
    up.popen.wait(DEADLINE)  # reap it (a zombie is not alive, but tidy)

    assert left == [], {p: kids.get(p, "cosim up") for p in left}
    if sig == signal.SIGTERM:
        assert up.popen.returncode == 130
        assert "interrupted" in up.output()


def test_a_killed_recorder_fails_the_run_and_its_file_replays(
        cosim_up: Callable[[list[str]], Up], tmp_path: Path) -> None:
    record = tmp_path / "run.mcap"
    up = cosim_up(["--record", str(record)])
    kids = up.wait_started(4)
    recorder = next(p for p, c in kids.items() if "compose.record.recorder" in c)
    deadline = time.monotonic() + DEADLINE
    while record.stat().st_size < WHOLE_CHUNKS:
        assert time.monotonic() < deadline, "the recording does not grow"
        time.sleep(0.05)

    os.kill(recorder, signal.SIGKILL)
    code = up.popen.wait(DEADLINE)

    assert code == 6
    lines = up.output().splitlines()
    died = [line for line in lines if "recorder died" in line]
    assert len(died) == 1, lines
    assert "exit code -9" in died[0]
    assert not any(line.startswith("recorded to") for line in lines)
    replay = subprocess.run([sys.executable, "-m", "compose", "replay", str(record)], cwd=ROOT,
                            capture_output=True, text=True, timeout=DEADLINE, check=False)
    assert replay.returncode == 0, replay.stderr
    assert "truncated (no summary or footer): recovered" in replay.stdout
    frames = next(line for line in replay.stdout.splitlines() if line.startswith("frames:"))
    assert int(frames.split()[1]) > 0
