"""The recorder says when it missed frames: received vs published, exit 7 (cosim up fails).

A real recorder process joins the test's Zenoh session, which plays world_sim and
publishes truth frames; frames the recorder never got (published before it joined, or
lost) must turn into one error line and exit status 7.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path

import pytest
import zenoh

from compose.run.launcher import free_port
from protocol.codec import encode
from protocol.errors import ExitCode
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkWriter
from protocol.messages import VehicleState, WorldTruth
from protocol.shell.session import TransportOptions, zenoh_config

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
DEADLINE = 30.0


@pytest.fixture
def session() -> Iterator[tuple[zenoh.Session, str]]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with zenoh.open(zenoh_config(TransportOptions(listen=(endpoint,)))) as s:
        yield s, endpoint


INCOMPLETE = ExitCode.RECORDING_INCOMPLETE


@pytest.mark.parametrize(("ticks", "from_zero", "code", "line"), [
    (range(10), True, 0, "frames received 10 of 10 published"),
    (range(4, 10), True, INCOMPLETE, "incomplete recording: frames received 6 of 10"),
    ((0, 1, 2, 5, 6), False, INCOMPLETE, "incomplete recording: frames received 5 of 7")])
def test_the_recorder_reports_frames_received_vs_published(
        tmp_path: Path, session: tuple[zenoh.Session, str], ticks: tuple[int, ...],
        from_zero: bool, code: int, line: str) -> None:
    zs, endpoint = session
    keys = RunKeys(f"loss-{os.getpid()}-{time.monotonic_ns() % 1_000_000}")
    joined = threading.Event()
    declared = ExitStack()  # undeclared in the finally block
    declared.enter_context(zs.liveliness().declare_subscriber(
        keys.alive("recorder"), lambda s: joined.set(), history=True))
    log = tmp_path / "recorder.log"
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "compose.record.recorder", "--run", keys.run,
             "--connect", endpoint,
             "--out", str(tmp_path / "run.mcap"), "--log-level", "INFO",
             *(["--from-frame-0"] if from_zero else [])],
            cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        assert joined.wait(DEADLINE), "the recorder's token never came"
        for tick in ticks:
            zs.put(keys.world_truth, encode(WorldTruth(tick, tick * 0.1, 1, (),
                                                       VehicleState(0.0, 0.0),
                                                       VehicleState(0.0, 0.0))),
                   congestion_control=zenoh.CongestionControl.BLOCK)
        # Sent after the truths on the same link: once it is in the tlog, all truths are in.
        zs.put(keys.uav_mavlink, MavlinkWriter(2, 1).heartbeat(2),
               congestion_control=zenoh.CongestionControl.BLOCK)
        tlog, deadline = tmp_path / "run.tlog", time.monotonic() + DEADLINE
        while not (tlog.exists() and tlog.stat().st_size >= 8 + 21):
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < deadline, "the marker frame never reached the tlog"
            time.sleep(0.02)  # polling interval, not a synchronisation sleep
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(DEADLINE) == code, log.read_text()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        declared.close()
    assert line in log.read_text()
