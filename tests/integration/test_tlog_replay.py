"""A recorded run's drone replays: ``cosim up --record`` then ``--uav-tlog run-uav.tlog``.

The patrol scenario's drone follows the UGV, so it moves. The recorder writes
``run-uav.tlog`` in simulation time; replayed as the observer replays it
(TlogUavSource, the pose at simulation time t), it gives the drone's recorded pose of
every frame, so the observer's footprint follows the recorded drone. The combined
``run.tlog`` with ``--source-system 2`` gives the same poses.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from protocol.codec import decode
from protocol.keys import RunKeys
from protocol.mavlink import as_received
from protocol.messages import WorldTruth
from uav_observer.shell.uav_source import TlogUavSource

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PATROL = ROOT / "compose" / "scenarios" / "patrol.toml"


def recorded_truths(path: Path, run: str) -> list[WorldTruth]:
    key = RunKeys(run).world_truth
    with path.open("rb") as f:
        return [decode(message.data, WorldTruth)
                for _, channel, message in make_reader(f).iter_messages()
                if channel.topic == key]


def test_the_recorded_uav_tlog_replays_the_drone_frame_by_frame(tmp_path: Path) -> None:
    record = tmp_path / "run.mcap"
    up = subprocess.run([sys.executable, "-m", "compose", "up", str(PATROL), "--quiet",
                         "--record", str(record), "--run", "tlogreplay", "--log-dir",
                         str(tmp_path / "logs")],
                        cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert up.returncode in (0, 3, 4), up.stdout + up.stderr  # the episode ran
    truths = recorded_truths(record, "tlogreplay")
    assert len(truths) > 50

    replay = TlogUavSource(tmp_path / "run-uav.tlog")
    assert replay.duration == pytest.approx(truths[-1].t - truths[0].t, abs=1e-3)
    moved = 0.0
    for truth in truths:
        want, got = as_received(truth.uav), replay.pose_at(truth.t)
        assert (got.x, got.y, got.z) == (want.x, want.y, want.z), truth.tick
        moved = max(moved, abs(want.x - truths[0].uav.x) + abs(want.y - truths[0].uav.y))
    assert moved > 1.0  # the drone really moved, so the footprint did too

    combined = TlogUavSource(tmp_path / "run.tlog", source_system=2)
    assert combined.poses == replay.poses
