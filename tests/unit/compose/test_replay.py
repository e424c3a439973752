"""Replay of recordings written by McapRecorder: decoding, drops, truncation, summary, plot."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path

import pytest

from compose.cli import replay as cmd_replay
from compose.record.recorder import McapRecorder
from compose.record.replay import format_summary, read_recording
from protocol.codec import encode
from protocol.errors import CosimError
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkWriter
from protocol.messages import (
    EventKind,
    ObstacleTruth,
    PlanState,
    Track,
    TrackList,
    VehicleState,
    WorldEvent,
    WorldTruth,
)
from protocol.scenario import Scenario, load_scenario, to_dict

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"
KEYS = RunKeys("replay-unit")
T0 = 1_700_000_000_000_000_000
DT_NS = 100_000_000


def truth(tick: int) -> WorldTruth:
    t = tick * 0.1
    obstacles = (ObstacleTruth(1, 8.0 - t, 2.0 + t, -1.0, 1.0, 0.25),
                 ObstacleTruth(2, 3.0, 7.0 - 0.5 * t, 0.0, -0.5, 0.25))
    return WorldTruth(tick, t, T0 + tick * DT_NS, obstacles, VehicleState(0.5 * t, 0.5 * t),
                      VehicleState(5.0, 5.0, -12.0), waypoint_index=0)


def tracks(tick: int) -> TrackList:
    cov = tuple(0.04 if i in (0, 5, 10, 15) else 0.0 for i in range(16))
    return TrackList(tick, tick * 0.1, T0 + tick * DT_NS + 1000,
                     (Track(1, 8.0 - tick * 0.1, 2.0 + tick * 0.1, -1.0, 1.0, cov, 0.25),),
                     source_tick=tick, source_stamp_ns=T0 + tick * DT_NS)


def plan(tick: int) -> PlanState:
    return PlanState(tick=tick, t=tick * 0.1, stamp_ns=T0 + tick * DT_NS + 2000, case=2,
                     most_critical_obstacle=1, intermediate_target=(0.5 * tick * 0.1 + 1.0, 0.0))


def record(path: Path, scenario: Scenario | None, ticks: int, final: EventKind | None,
           extra: Sequence[tuple[str, bytes]] = ()) -> None:
    """A synthetic episode: truth, tracks, plan and a heartbeat per frame, then ``final``."""
    rec = McapRecorder(path, KEYS)
    if scenario is not None:
        rec.add_scenario(scenario, T0)
    uav = MavlinkWriter(2, 1)
    for k in range(ticks):
        t_ns = T0 + k * DT_NS + 500
        rec.write(KEYS.world_truth, encode(truth(k)), t_ns)
        rec.write(KEYS.uav_tracks, encode(tracks(k)), t_ns + 1)
        rec.write(KEYS.ugv_plan, encode(plan(k)), t_ns + 2)
        rec.write(KEYS.uav_mavlink, uav.heartbeat(2) + uav.local_position(truth(k).uav, k * 0.1),
                  t_ns + 3)
    for key, payload in extra:
        rec.write(key, payload, T0 + ticks * DT_NS)
    if final is not None:
        last = ticks - 1
        rec.write(KEYS.world_events, encode(WorldEvent(last, last * 0.1, T0 + last * DT_NS, final,
                                                       obstacle_id=1)), T0 + ticks * DT_NS + 1)
    rec.close()


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario(PAPER)


def test_read_recording_returns_the_scenario_and_every_message(tmp_path: Path,
                                                               scenario: Scenario) -> None:
    path = tmp_path / "run.mcap"
    record(path, scenario, 30, EventKind.GOAL_REACHED)
    got_scenario, run = read_recording(path)
    assert got_scenario is not None
    assert to_dict(got_scenario) == to_dict(scenario)
    assert run.truths == [truth(k) for k in range(30)]
    assert run.tracks == [tracks(k) for k in range(30)]
    assert run.plans == [plan(k) for k in range(30)]
    assert [e.kind for e in run.events] == [EventKind.GOAL_REACHED]
    assert (run.run, run.complete, run.outcome) == ("replay-unit", True, "success")
    assert run.counts == {KEYS.world_truth: 30, KEYS.uav_tracks: 30, KEYS.ugv_plan: 30,
                          KEYS.uav_mavlink: 30, KEYS.world_events: 1}
    assert run.mavlink_frames == {KEYS.uav_mavlink: 60}
    assert run.drops.total() == 0
    assert run.sim_duration == pytest.approx(2.9)
    # Wall time from the publish times: the producers' stamps (receive time for MAVLink).
    assert run.wall_duration == pytest.approx(2.9, abs=1e-5)
    assert run.foxglove["/world/scene"] == 30
    assert run.foxglove["/uav/tracks"] == 30


@pytest.mark.parametrize(("final", "outcome"), [
    (EventKind.COLLISION, "collision"), (EventKind.TIMEOUT, "timeout"),
    (EventKind.WAYPOINT_REACHED, "unfinished"), (None, "unfinished")])
def test_outcome_comes_from_the_final_event(tmp_path: Path, final: EventKind | None,
                                            outcome: str) -> None:
    path = tmp_path / "run.mcap"
    record(path, None, 3, final)
    assert read_recording(path)[1].outcome == outcome


def test_a_corrupt_payload_is_counted_as_a_drop(tmp_path: Path,
                                                caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "run.mcap"
    future = encode(truth(99)).replace(b"\xaeschema_version\x01", b"\xaeschema_version\x07")
    record(path, None, 5, EventKind.TIMEOUT,
           extra=[(KEYS.world_truth, b"\xc1\x00garbage"), (KEYS.world_truth, future),
                  (KEYS.ugv_command, b"\xfd\x09not a frame")])
    with caplog.at_level(logging.WARNING, logger="compose.record.replay"):
        _, run = read_recording(path)
    assert len(run.truths) == 5
    assert run.drops == {KEYS.world_truth: 2, KEYS.ugv_command: 1}
    assert run.outcome == "timeout"  # the drops did not stop the reading
    assert sum("dropped" in r.getMessage() for r in caplog.records) == 3
    assert "decode drops: 3" in format_summary(path, run)


def test_a_file_cut_inside_a_chunk_reads_up_to_the_last_whole_record(tmp_path: Path,
                                                                     scenario: Scenario) -> None:
    path = tmp_path / "run.mcap"
    record(path, scenario, 200, EventKind.GOAL_REACHED)
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[:len(data) * 2 // 3])  # somewhere inside a chunk or an index
    got_scenario, run = read_recording(cut)
    assert got_scenario is not None
    assert got_scenario.name == scenario.name
    assert not run.complete
    assert run.outcome == "unfinished"
    assert 0 < len(run.truths) < 200
    assert run.truths == [truth(k) for k in range(len(run.truths))]
    assert "truncated" in format_summary(cut, run)


def test_not_an_mcap_file_is_a_cosim_error(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(b"hello, not a recording")
    with pytest.raises(CosimError, match="not an MCAP file"):
        read_recording(path)


def replay_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cmd_replay.add_parser(parser.add_subparsers())
    return parser.parse_args(["replay", *argv])


def test_cosim_replay_prints_the_summary_and_draws_a_png(tmp_path: Path, scenario: Scenario,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    path, png = tmp_path / "run.mcap", tmp_path / "plots" / "run.png"
    record(path, scenario, 30, EventKind.COLLISION)
    args = replay_args([str(path), "--plot", str(png)])
    assert args.handler(args) == 0
    out = capsys.readouterr().out
    assert "frames: 30 (tick 0..29)" in out
    assert "outcome: collision at t=2.9 s" in out
    assert f"{KEYS.world_truth}: 30" in out
    assert f"plot written to {png}" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cosim_replay_without_a_scenario_cannot_plot(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    record(path, None, 3, None)
    args = replay_args([str(path), "--plot", str(tmp_path / "x.png")])
    with pytest.raises(CosimError, match="no scenario"):
        args.handler(args)
    assert not (tmp_path / "x.png").exists()
