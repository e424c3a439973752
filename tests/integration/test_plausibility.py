"""Forgeries a copied identity lets through are caught by physics (unsecured, lockstep).

An outside Zenoh session copies the observer's ``source_info`` from each genuine track
list and re-publishes it with a phantom obstacle (a second list for a frame already
seen) and 2 s in the future, and stamps telemetry with the UGV's own MAVLink ids 1.5 s
ahead, placing the UGV at the goal. Every forgery is rejected and counted by the
planner's plausibility checks, and the trajectory equals the in-process twin's.
"""

from __future__ import annotations

import dataclasses
import queue
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh

from compose.run.inprocess import run_episode
from compose.run.launcher import up
from protocol.codec import decode, encode
from protocol.keys import RunKeys
from protocol.mavlink import UGV_SYSTEM, MavlinkWriter
from protocol.messages import Track, TrackList, VehicleState, WorldTruth
from protocol.scenario import load_scenario, with_overrides
from protocol.shell.session import TransportOptions, zenoh_config
from tests.integration.outside import OutsideSession

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                       {"seed": 2})
DT = PAPER.map.dt
AHEAD = 15
"""Frames (1.5 s) the forged telemetry runs ahead of the newest genuine frame."""
GOAL = PAPER.waypoints[-1]


def trajectory(truths: list[WorldTruth]) -> list[tuple[Any, ...]]:
    return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy, t.obstacles) for t in truths]


class Mimic(OutsideSession):
    """Copies the observer's source_info onto forged lists; forges telemetry ahead."""

    def __init__(self, endpoint: str, keys: RunKeys) -> None:
        self.conf = zenoh_config(TransportOptions(listen=(), connect=(endpoint,),
                                                  connect_retry=True))
        self.keys = keys
        self.samples: queue.Queue[tuple[bytes, Any]] = queue.Queue()
        self.tracks_sent = self.telemetry_sent = 0
        super().__init__()

    def _on_tracks(self, sample: zenoh.Sample) -> None:
        self.samples.put((sample.payload.to_bytes(), sample.source_info))

    def _run(self) -> None:
        tx = MavlinkWriter(UGV_SYSTEM, 1)
        phantom = Track(99, 5.0, 5.0, 0.0, 0.0, (0.01,) + (0.0,) * 15, 1.0)
        with zenoh.open(self.conf) as session:
            sub = session.declare_subscriber(self.keys.uav_tracks, self._on_tracks)
            while not self.stop.is_set():
                try:
                    payload, info = self.samples.get(timeout=0.05)
                except queue.Empty:
                    continue
                if info is None:
                    continue
                genuine = decode(payload, TrackList)
                if any(t.id == phantom.id for t in genuine.tracks):
                    continue  # one of its own forgeries, heard back
                again = dataclasses.replace(genuine, tracks=(*genuine.tracks, phantom))
                future = dataclasses.replace(again, tick=genuine.tick + 20,
                                             source_tick=genuine.source_tick + 20)
                for forged in (again, future):
                    session.put(self.keys.uav_tracks, encode(forged), source_info=info)
                    self.tracks_sent += 1
                t = (genuine.tick + AHEAD) * DT
                session.put(self.keys.ugv_telemetry,
                            tx.local_position(VehicleState(*GOAL), t))
                self.telemetry_sent += 1
            sub.undeclare()


def test_mimicked_tracks_and_early_telemetry_are_rejected_and_counted(
        run_name: str, tmp_path: Path, free_port: int, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    twin = run_episode(PAPER, record=True)
    assert twin.recording is not None
    show_logs(tmp_path)
    with Mimic(f"tcp/127.0.0.1:{free_port}", RunKeys(run_name)) as mimic:
        result = up(PAPER, run_name, status=None, log_dir=tmp_path, port=free_port)

    assert mimic.tracks_sent > 0
    assert mimic.telemetry_sent > 0
    planner = log_counts((tmp_path / "ugv_planner.log").read_text())
    assert planner["foreign_tracks"] == 0  # the copied source_info passed the old check
    assert planner["implausible_tracks"] > 0
    assert planner["implausible_telemetry"] > 0
    assert result.outcome == twin.outcome
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
