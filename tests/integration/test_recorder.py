"""The recorder as a real process: joins a run, records truth and MAVLink, stops on SIGINT."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path

import msgpack
import pytest
import zenoh
from mcap.reader import make_reader

from compose.record.replay import read_recording
from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkWriter
from protocol.messages import ObstacleTruth, VehicleState, VelocityCommand, WorldTruth
from protocol.scenario import load_scenario, to_dict
from protocol.shell.session import TransportOptions, zenoh_config

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"
DEADLINE = 20.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def truth(tick: int) -> WorldTruth:
    return WorldTruth(tick, tick * 0.1, time.time_ns(),
                      (ObstacleTruth(1, 5.0, 5.0 + tick * 0.1, 0.0, 1.0, 0.25),),
                      VehicleState(0.2 * tick, 0.2 * tick), VehicleState(5.0, 5.0, -12.0))


class TokenWatch:
    """Liveliness PUT/DELETE of one key, waited on with a deadline."""

    def __init__(self, key: str) -> None:
        self.key = key
        self.alive = threading.Event()
        self.gone = threading.Event()

    def __call__(self, sample: zenoh.Sample) -> None:
        if str(sample.key_expr) != self.key:
            return
        (self.alive if sample.kind == zenoh.SampleKind.PUT else self.gone).set()


def wait_until(condition: Callable[[], bool], proc: subprocess.Popen[bytes], what: str) -> None:
    deadline = time.monotonic() + DEADLINE
    while not condition():
        assert proc.poll() is None, f"recorder exited with {proc.returncode} before {what}"
        assert time.monotonic() < deadline, f"no {what} after {DEADLINE} s"
        time.sleep(0.02)  # polling interval, not a synchronisation sleep


@pytest.fixture
def session() -> Iterator[tuple[zenoh.Session, str]]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with zenoh.open(zenoh_config(TransportOptions(listen=(endpoint,)))) as s:
        yield s, endpoint


@pytest.mark.parametrize("scenario_from", ["file", "queryable"])
def test_recorder_process_records_truth_and_mavlink_until_sigint(
        tmp_path: Path, session: tuple[zenoh.Session, str], scenario_from: str) -> None:
    zs, endpoint = session
    keys = RunKeys(f"rec-{os.getpid()}-{time.monotonic_ns() % 1_000_000}")
    out, tlog = tmp_path / "run.mcap", tmp_path / "run.tlog"
    served = msgpack.packb(to_dict(replace(load_scenario(PAPER), name="served")))
    declared = ExitStack()  # undeclared in the finally block
    declared.enter_context(zs.declare_queryable(keys.world_scenario,
                                                lambda q: q.reply(keys.world_scenario, served)))
    scenario_args = ["--scenario", str(PAPER)] if scenario_from == "file" else []
    watch = TokenWatch(keys.alive("recorder"))
    declared.enter_context(zs.liveliness().declare_subscriber(keys.alive("recorder"), watch,
                                                              history=True))
    stderr = (tmp_path / "recorder.stderr").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "compose.record.recorder", "--run", keys.run, "--connect", endpoint,
         *scenario_args, "--out", str(out), "--log-level", "DEBUG"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        wait_until(watch.alive.is_set, proc, "liveliness token")
        uav, planner = MavlinkWriter(2, 1), MavlinkWriter(245, 1)
        truths = [encode(truth(k)) for k in range(10)]
        frames = [uav.heartbeat(2) + uav.local_position(VehicleState(5.0, 5.0, -12.0), 0.1),
                  planner.velocity_setpoint(VelocityCommand(1, 0.1, 1.0, 0.5))]
        block = zenoh.CongestionControl.BLOCK
        for payload in truths:
            zs.put(keys.world_truth, payload, congestion_control=block)
        # Sent after the truths on the same link, so a complete tlog means all arrived.
        zs.put(keys.uav_mavlink, frames[0], congestion_control=block)
        zs.put(keys.ugv_command, frames[1], congestion_control=block)
        tlog_size = 3 * 8 + sum(map(len, frames))
        wait_until(lambda: tlog.exists() and tlog.stat().st_size >= tlog_size, proc, "tlog")

        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=DEADLINE) == 0
        deadline = time.monotonic() + DEADLINE
        while not watch.gone.wait(0.05):
            assert time.monotonic() < deadline, "liveliness token not undeclared"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        stderr.close()
        declared.close()
        print((tmp_path / "recorder.stderr").read_text())  # shown by pytest on failure

    scenario, run = read_recording(out)
    assert run.complete
    assert run.run == keys.run
    assert scenario is not None
    assert scenario.name == ("paper" if scenario_from == "file" else "served")
    assert [encode(t) for t in run.truths] == truths
    assert run.counts == {keys.world_truth: 10, keys.uav_mavlink: 1, keys.ugv_command: 1}
    assert run.mavlink_frames == {keys.uav_mavlink: 2, keys.ugv_command: 1}
    data = tlog.read_bytes()
    assert len(data) == tlog_size
    expected = [frames[0][:21], frames[0][21:], frames[1]]  # HEARTBEAT is 21 bytes
    pos = 0
    for frame in expected:
        assert data[pos + 8:pos + 8 + len(frame)] == frame
        pos += 8 + len(frame)
    # The Foxglove view beside the raw record: protobuf schemas, log time = simulation time.
    with out.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {ch.topic: summary.schemas[ch.schema_id].name
                   for ch in summary.channels.values() if ch.schema_id}
        times = [m.log_time for _, ch, m in reader.iter_messages(topics=["/world/scene"])]
    assert schemas["/world/scene"] == "foxglove.SceneUpdate"
    assert schemas["/tf"] == "foxglove.FrameTransforms"
    assert schemas["/ugv/path"] == "foxglove.PosesInFrame"
    assert (min(times), max(times), len(times)) == (0, 900_000_000, 10)
