"""Foxglove channels in a recording of a real in-process episode, read back with ``mcap``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from compose.cli.overrides import apply_overrides
from compose.record.recorder import McapRecorder
from compose.run.inprocess import run_episode
from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.scenario import load_scenario

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"
KEYS = RunKeys("fox")
T0 = 1_700_000_000_000_000_000
PROTOBUF = {"/world/scene": "foxglove.SceneUpdate", "/world/collisions": "foxglove.SceneUpdate",
            "/uav/tracks": "foxglove.SceneUpdate", "/ugv/plan/scene": "foxglove.SceneUpdate",
            "/tf": "foxglove.FrameTransforms", "/ugv/path": "foxglove.PosesInFrame"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float, int, str]:
    """An episode with the tracker, recorded as the recorder process would (wall receive times)."""
    scenario = apply_overrides(load_scenario(PAPER), ['sensor.perception="tracker"'], 2)
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    rec = result.recording
    path = tmp_path_factory.mktemp("fox") / "run.mcap"
    recorder = McapRecorder(path, KEYS)
    recorder.add_scenario(scenario, T0)
    for k, truth in enumerate(rec.truths):
        t_ns = T0 + k * 1_000_000  # a lockstep run: 1 ms of wall time per frame
        recorder.write(KEYS.world_truth, encode(truth), t_ns)
        if k < len(rec.tracks):
            recorder.write(KEYS.uav_tracks, encode(rec.tracks[k]), t_ns + 1)
            recorder.write(KEYS.ugv_plan, encode(rec.plans[k]), t_ns + 2)
    for event in rec.events:
        recorder.write(KEYS.world_events, encode(event), T0 + len(rec.truths) * 1_000_000)
    recorder.close()
    return path, result.time, len(rec.truths), result.outcome


def test_foxglove_channels_have_protobuf_schemas_and_simulation_log_times(
        recorded: tuple[Path, float, int, str]) -> None:
    path, end_t, frames, outcome = recorded
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        channels = {ch.topic: ch for ch in summary.channels.values()}
        scene = [m.log_time for _, _, m in reader.iter_messages(topics=["/world/scene"])]
    for topic, name in PROTOBUF.items():
        if topic == "/world/collisions" and outcome != "collision":
            continue
        schema = summary.schemas[channels[topic].schema_id]
        assert (schema.name, schema.encoding, channels[topic].message_encoding) == (
            name, "protobuf", "protobuf")
    for topic in ("/ugv/plan", "/world/events", "/metrics"):
        assert summary.schemas[channels[topic].schema_id].encoding == "jsonschema"
        assert channels[topic].message_encoding == "json"
    # One scene per frame; log times span the simulated duration, not the 1 ms frames.
    assert len(scene) == frames
    assert (min(scene), max(scene)) == (0, round(end_t * 1e9))
    assert end_t > 3.0


def test_metrics_and_events_are_readable_json(recorded: tuple[Path, float, int, str]) -> None:
    path, end_t, frames, outcome = recorded
    with path.open("rb") as f:
        reader = make_reader(f)
        metrics = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/metrics"])]
    with path.open("rb") as f:
        events = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(
            topics=["/world/events"])]
    assert len(metrics) == frames
    assert metrics[-1]["t"] == pytest.approx(end_t)
    assert all(m["track_latency"] >= 0 for m in metrics[1:])
    assert events[-1]["kind"] == {"success": "goal_reached"}.get(outcome, outcome)


def test_replay_to_foxglove_converts_a_raw_only_receive_time_recording(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from compose.cli.main import main

    scenario = apply_overrides(load_scenario(PAPER), [], 4)
    rec = run_episode(scenario, record=True).recording
    assert rec is not None
    old = tmp_path / "old.mcap"
    recorder = McapRecorder(old, KEYS, foxglove=False, log_time="receive")  # as before
    recorder.add_scenario(scenario, T0)
    for k, truth in enumerate(rec.truths):
        recorder.write(KEYS.world_truth, encode(truth), T0 + k * 1_000_000)
    recorder.close()
    new = tmp_path / "new.mcap"
    assert main(["replay", str(old), "--to-foxglove", str(new)]) == 0
    assert f"wrote {new}: {len(rec.truths)} raw messages" in capsys.readouterr().out
    with new.open("rb") as f:
        reader = make_reader(f)
        raw = [m.data for _, _, m in reader.iter_messages(topics=[KEYS.world_truth])]
    with new.open("rb") as f:
        scene = [m.log_time for _, _, m in make_reader(f).iter_messages(topics=["/world/scene"])]
    assert raw == [encode(t) for t in rec.truths]  # the raw record, byte for byte
    assert (scene[0], scene[-1]) == (0, round(rec.truths[-1].t * 1e9))
    assert main(["replay", str(old), "--to-foxglove", str(new)]) == 2  # never overwrites
