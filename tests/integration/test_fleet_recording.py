"""A fleet recorded as processes: a tlog and a Foxglove channel set per vehicle.

The 5-UGV, 2-UAV fleet of test_fleet_processes (tests/fleets.py's SMALL_FLEET) runs with
``cosim up --record``: each vehicle's tlog holds its own MAVLink system ids alone
(pymavlink reads it back), and the MCAP holds one channel set per vehicle whose poses are
the in-process fleet's trajectory (as LOCAL_POSITION_NED carries it: float32). The live
view serves the same channel sets.
"""

from __future__ import annotations

import asyncio
import json
import struct
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import websockets
from mcap.reader import make_reader
from pymavlink import mavutil
from websockets.typing import Subprotocol

from compose.record.foxglove_convert import to_foxglove
from compose.run.fleet_inprocess import run_fleet_episode
from compose.run.fleet_plot import recorded_fleet
from compose.run.fleet_up import FleetUpResult, fleet_children, up_fleet
from compose.run.launcher import free_port
from protocol.fleet import uav_ids, ugv_ids
from protocol.fleet_processes import planner_system, uav_system, ugv_system
from protocol.scenario import Scenario, load_scenario
from tests.fleets import ROOT, start_fleet, write_fleet

pytestmark = pytest.mark.integration

DEADLINE = 60.0


def _fields(data: bytes) -> Iterator[tuple[int, int | bytes]]:
    """(field number, value) of a protobuf message: varints, doubles as raw 8 bytes."""
    pos = 0
    while pos < len(data):
        key, pos = _varint(data, pos)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(data, pos)
            yield number, value
        elif wire == 1:
            yield number, data[pos:pos + 8]
            pos += 8
        elif wire == 2:
            size, pos = _varint(data, pos)
            yield number, data[pos:pos + size]
            pos += size
        else:
            assert wire == 5, f"wire type {wire}"
            yield number, data[pos:pos + 4]
            pos += 4


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            return value, pos


def _position(pose_in_frame: bytes) -> tuple[float, float]:
    """x, y of a foxglove.PoseInFrame (pose = 3, position = 1, x = 1, y = 2)."""
    pose = next(v for n, v in _fields(pose_in_frame) if n == 3)
    assert isinstance(pose, bytes)
    position = next(v for n, v in _fields(pose) if n == 1)
    assert isinstance(position, bytes)
    xy = {n: struct.unpack("<d", v)[0] for n, v in _fields(position) if isinstance(v, bytes)}
    return xy.get(1, 0.0), xy.get(2, 0.0)


@dataclass(frozen=True)
class Recorded:
    mcap: Path
    scenario: Scenario
    result: FleetUpResult
    run: str


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    tmp = tmp_path_factory.mktemp("fleet-rec")
    path = write_fleet(tmp)
    scenario = load_scenario(path)
    out, run = tmp / "fleet.mcap", f"frec-{uuid.uuid4().hex[:8]}"
    result = up_fleet(scenario, run, log_dir=tmp / "logs", status=None, record=str(out))
    assert result.exit_code == 0, (tmp / "logs" / "recorder.log").read_text()
    return Recorded(out, scenario, result, run)


def test_each_vehicle_has_its_own_tlog_with_its_own_system_ids(
        recorded: Recorded) -> None:
    out, scenario = recorded.mcap, recorded.scenario
    tlogs = sorted(p.name for p in out.parent.glob("*.tlog"))
    ugvs, uavs = ugv_ids(scenario), uav_ids(scenario)
    assert tlogs == sorted(["fleet.tlog", *(f"fleet-ugv-{u}.tlog" for u in ugvs),
                            *(f"fleet-uav-{d}.tlog" for d in uavs)])
    expected = {**{f"ugv-{u}": {ugv_system(i), planner_system(i)} for i, u in enumerate(ugvs)},
                **{f"uav-{d}": {uav_system(j)} for j, d in enumerate(uavs)}}
    for vehicle, systems in expected.items():
        log = mavutil.mavlink_connection(str(out.with_name(f"fleet-{vehicle}.tlog")))
        seen: set[int] = set()
        positions = 0
        try:
            while (m := log.recv_match()) is not None:
                seen.add(m.get_srcSystem())
                positions += m.get_type() == "LOCAL_POSITION_NED"
        finally:
            log.close()
        assert seen == systems, vehicle
        assert positions > 10, vehicle


def test_each_vehicle_has_its_foxglove_channels_and_its_poses_are_the_in_process_ones(
        recorded: Recorded) -> None:
    out, scenario = recorded.mcap, recorded.scenario
    twin = run_fleet_episode(scenario, record=True)
    with out.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {ch.topic: summary.schemas[ch.schema_id].name
                   for ch in summary.channels.values() if ch.schema_id}
        poses: dict[str, dict[int, tuple[float, float]]] = {}
        topics = [t for t in schemas if t.endswith("/pose")]
        for _, ch, m in reader.iter_messages(topics=topics):
            poses.setdefault(ch.topic, {}).setdefault(m.log_time, _position(m.data))
    ugvs, uavs = ugv_ids(scenario), uav_ids(scenario)
    for u in ugvs:
        assert schemas[f"/ugv/{u}/pose"] == "foxglove.PoseInFrame"
        assert schemas[f"/ugv/{u}/plan"] == "cosim.PlanState"
        assert schemas[f"/ugv/{u}/events"] == "cosim.WorldEvent"
    assert schemas["/ugv/c/tracks"] == "foxglove.SceneUpdate"  # fused: both drones serve c
    for d in uavs:
        assert schemas[f"/uav/{d}/tracks"] == "foxglove.SceneUpdate"
        assert schemas[f"/uav/{d}/footprint"] == "foxglove.SceneUpdate"
    assert "/ugv/path" not in schemas  # no one-vehicle view of a fleet's first UGV
    assert "/metrics" not in schemas
    f32 = np.float32
    for i, u in enumerate(ugvs):
        got = [poses[f"/ugv/{u}/pose"][k] for k in sorted(poses[f"/ugv/{u}/pose"])]
        want = [(float(f32(t.ugvs[i].x)), float(f32(t.ugvs[i].y))) for t in twin.truths]
        assert got == want[:len(got)], u
        assert len(got) >= len(want) - 1, u
    for j, d in enumerate(uavs):
        got = [poses[f"/uav/{d}/pose"][k] for k in sorted(poses[f"/uav/{d}/pose"])]
        want = [(float(f32(t.uavs[j].x)), float(f32(t.uavs[j].y))) for t in twin.truths]
        assert got == want[:len(got)], d


def test_a_fleet_recording_converted_again_has_the_same_per_vehicle_channels(
        recorded: Recorded, tmp_path: Path) -> None:
    """``cosim replay --to-foxglove`` feeds the raw channels through the recorder: the
    per-vehicle channels come back, message for message."""
    out = recorded.mcap
    again = tmp_path / "again.mcap"
    to_foxglove(out, again)

    def vehicle_messages(path: Path) -> dict[str, list[bytes]]:
        with path.open("rb") as f:
            got: dict[str, list[bytes]] = {}
            for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
                if ch.schema_id and ch.topic.startswith(("/ugv/", "/uav/")):
                    got.setdefault(ch.topic, []).append(m.data)
        return got

    before, after = vehicle_messages(out), vehicle_messages(again)
    assert "/uav/east/footprint" in after
    assert after == before


async def _vehicle_channels(port: int, wanted: set[str], view: Any) -> dict[str, Any]:
    """The channels the view advertises, once ``wanted`` are among them, and a binary
    message of the first (a plain WebSocket client, subprotocol foxglove.sdk.v1)."""
    deadline = time.monotonic() + DEADLINE
    while True:
        view.check_running()
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}",
                                          subprotocols=[Subprotocol("foxglove.sdk.v1")])
            break
        except OSError:
            assert time.monotonic() < deadline, "the view never listened"
            await asyncio.sleep(0.05)
    async with ws:
        channels: dict[str, Any] = {}
        while not wanted <= set(channels):
            message = json.loads(await asyncio.wait_for(ws.recv(), DEADLINE))
            if message["op"] == "advertise":
                channels.update({c["topic"]: c for c in message["channels"]})
        first = channels[sorted(wanted)[0]]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 3, "channelId": first["id"]}]}))
        while not isinstance(data := await asyncio.wait_for(ws.recv(), DEADLINE), bytes):
            pass
        channels["data"] = data
        return channels


def test_the_live_view_of_a_fleet_serves_each_vehicles_channels(
        cosim: Any, tmp_path: Path) -> None:
    """world_sim waits for the view's token, so the view sees the fleet's frame 0."""
    port = free_port()  # the fixture's port is the test session's Zenoh endpoint
    path = write_fleet(tmp_path)
    scenario = load_scenario(path)
    nodes = start_fleet(cosim, path, scenario, "view")
    world = nodes[0]
    view = cosim.start("view", "compose.record.view", [
        "--scenario", str(path), "--port", str(port), "--rate", "20", "--wait", "0",
        "--linger", "60"])
    wanted = {*(f"/ugv/{u}/pose" for u in ugv_ids(scenario)), "/ugv/c/tracks",
              *(f"/uav/{d}/{what}" for d in uav_ids(scenario)
                for what in ("pose", "footprint", "tracks"))}
    channels = asyncio.run(_vehicle_channels(port, wanted, view))
    assert channels["/ugv/a/pose"]["schemaName"] == "foxglove.PoseInFrame"
    assert channels["/uav/west/footprint"]["schemaName"] == "foxglove.SceneUpdate"
    assert channels["/ugv/a/pose"]["encoding"] == "protobuf"
    data = channels["data"]
    assert (data[0], int.from_bytes(data[1:5], "little")) == (1, 3)  # message data, sub 3
    assert world.popen.wait(timeout=120) == 0, world.log()
    assert len(nodes) == 1 + len(fleet_children(scenario))


def test_the_drawing_of_a_fleet_run_as_processes_is_its_recording_and_in_process_paths(
        recorded: Recorded) -> None:
    """``cosim run fleet --plot`` as processes draws from the recording: its obstacles
    and robots are the in-process episode's, the robots as LOCAL_POSITION_NED (float32)."""
    s = recorded.scenario
    drawn = recorded_fleet(s, recorded.mcap, recorded.run, recorded.result.outcome,
                           recorded.result.ends)
    twin = run_fleet_episode(s, record=True)
    assert [v.outcome for v in drawn.vehicles] == [v.outcome for v in twin.vehicles]
    assert len(drawn.truths) >= len(twin.truths) - 1
    f32 = np.float32
    for got, want in zip(drawn.truths, twin.truths, strict=False):
        assert got.tick == want.tick
        assert got.obstacles == want.obstacles
        assert [(u.x, u.y) for u in got.ugvs] == [(float(f32(u.x)), float(f32(u.y)))
                                                  for u in want.ugvs]
        assert [(d.x, d.y) for d in got.uavs] == [(float(f32(d.x)), float(f32(d.y)))
                                                  for d in want.uavs]


def test_cosim_run_plot_of_a_fleet_as_processes_writes_the_drawing(tmp_path: Path) -> None:
    path, png = write_fleet(tmp_path), tmp_path / "fleet.png"
    done = subprocess.run([sys.executable, "-m", "compose", "run", str(path), "--plot",
                           str(png)], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout + done.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
