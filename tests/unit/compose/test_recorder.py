"""McapRecorder without Zenoh: what it writes, how a crash truncates it, the tlog it keeps.

Also the deployment files shipped beside it: the Zenoh JSON5 configs and the compose file.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import pytest
import zenoh
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from pymavlink import mavutil

from compose.record.recorder import McapRecorder
from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkWriter
from protocol.messages import ObstacleTruth, VehicleState, WorldTruth
from tests.fleets import Drone, fleet_toml, write_fleet

COMPOSE = Path(__file__).resolve().parents[3] / "compose"
KEYS = RunKeys("unit")
T0 = 1_700_000_000_000_000_000
"""A receive time (ns) in this century, so tlog microseconds look real."""


def truth(tick: int) -> WorldTruth:
    obstacles = tuple(ObstacleTruth(i, 1.0 + i + 0.01 * tick, 2.0 - 0.02 * tick, 0.1, -0.2, 0.25)
                      for i in range(5))
    return WorldTruth(tick, tick * 0.1, T0 - 5_000 + tick * 100_000_000, obstacles,
                      VehicleState(0.1 * tick, 0.1 * tick), VehicleState(5.0, 5.0, -12.0))


def read_all(path: Path) -> list[tuple[str, str, bytes, int, int]]:
    """(topic, encoding, payload, log_time, publish_time) of every message, in file order."""
    with path.open("rb") as f:
        reader = make_reader(f)
        return [(ch.topic, ch.message_encoding, m.data, m.log_time, m.publish_time)
                for _, ch, m in reader.iter_messages(log_time_order=False)]


def test_messages_read_back_with_keys_payloads_and_times(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    rec = McapRecorder(out, KEYS, tmp_path / "run.tlog", foxglove=False, log_time="receive")
    uav = MavlinkWriter(2, 1)
    frame = uav.heartbeat(mavutil.mavlink.MAV_TYPE_QUADROTOR)
    written = [(KEYS.world_truth, encode(truth(0)), T0), (KEYS.uav_mavlink, frame, T0 + 10),
               (KEYS.world_truth, encode(truth(1)), T0 + 20),
               (f"{KEYS.prefix}/debug/note", b"free text", T0 + 30)]
    for key, payload, t in written:
        rec.write(key, payload, t)
    rec.close()

    got = read_all(out)
    assert [(k, p, t) for k, _, p, t, _ in got] == written
    assert [e for _, e, _, _, _ in got] == ["msgpack", "mavlink2", "msgpack", "octet-stream"]
    # publish_time: the truth's own stamp_ns; receive time where there is none.
    assert [pt for *_, pt in got] == [truth(0).stamp_ns, T0 + 10, truth(1).stamp_ns, T0 + 30]
    with out.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert summary.statistics is not None
    assert summary.statistics.message_count == 4


def test_undecodable_msgpack_is_recorded_as_is_with_receive_time(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    rec = McapRecorder(out, KEYS, log_time="receive")
    rec.write(KEYS.world_truth, b"\xc1 not msgpack", T0)
    rec.close()
    assert read_all(out) == [(KEYS.world_truth, "msgpack", b"\xc1 not msgpack", T0, T0)]


def test_crash_loses_at_most_the_last_chunk(tmp_path: Path) -> None:
    chunk_size = 1024
    out = tmp_path / "run.mcap"
    rec = McapRecorder(out, KEYS, chunk_size=chunk_size, foxglove=False)
    payloads = [encode(truth(k)) for k in range(25)]  # 2 per chunk: the last is open
    for k, payload in enumerate(payloads):
        rec.write(KEYS.world_truth, payload, T0 + k)
    # The "crash": take the bytes on disk now, without close(). Without the flush after
    # each chunk, up to a file buffer (8 KiB, several chunks) would still be in memory.
    crashed = out.read_bytes()
    rec.close()

    survived: list[bytes] = []

    def read_until_the_end() -> None:
        for _, _, msg in NonSeekingReader(io.BytesIO(crashed)).iter_messages(
                log_time_order=False):
            survived.append(msg.data)
    with pytest.raises(EndOfFile):  # no footer: the reader runs off the end after a whole record
        read_until_the_end()

    record_size = 31 + len(payloads[0])  # opcode, length, channel, sequence, 2 times + data
    per_chunk = math.ceil(chunk_size / record_size) + 1
    assert survived == payloads[:len(survived)]
    assert len(payloads) - per_chunk <= len(survived) < len(payloads)


def test_tlog_holds_every_mavlink_frame_for_mavutil(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    # mavutil changes process-wide state (docs/stack-notes.md M1-M3): put it all back afterwards.
    monkeypatch.setenv("MAVLINK20", "1")
    monkeypatch.setattr(mavutil, "mavlink", mavutil.mavlink)
    monkeypatch.setattr(mavutil, "current_dialect", mavutil.current_dialect)
    uav, ugv = MavlinkWriter(2, 1), MavlinkWriter(1, 1)
    pose = VehicleState(1.5, -2.0, -12.0, 0.5, 0.25, 0.0, 0.3)
    tlog = tmp_path / "run.tlog"
    rec = McapRecorder(tmp_path / "run.mcap", KEYS, tlog)
    # One payload with two frames, then one frame on another MAVLink key, then garbage.
    rec.write(KEYS.uav_mavlink, uav.heartbeat(mavutil.mavlink.MAV_TYPE_QUADROTOR)
              + uav.local_position(pose, 1.2), T0)
    rec.write(KEYS.ugv_telemetry, ugv.attitude(pose, 1.3), T0 + 1_000_000)
    rec.write(KEYS.ugv_command, b"\xfd\x09garbage", T0 + 2_000_000)
    rec.write(KEYS.world_truth, encode(truth(0)), T0 + 3_000_000)  # not MAVLink: not in tlog
    rec.close()
    assert (rec.tlog_frames, rec.bad_mavlink) == (3, 1)

    conn = mavutil.mavlink_connection(str(tlog), dialect="common")
    try:
        msgs = []
        while (m := conn.recv_match(blocking=False)) is not None:
            msgs.append(m)
    finally:
        conn.close()
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "LOCAL_POSITION_NED", "ATTITUDE"]
    assert msgs[1].x == pytest.approx(1.5)
    assert msgs[1].time_boot_ms == 1200
    assert [m.get_srcSystem() for m in msgs] == [2, 2, 1]
    # simulation time from the first frame's receive time: t = 0 (no time_boot_ms yet), 1.2, 1.3
    assert [m._timestamp for m in msgs] == pytest.approx([T0 * 1e-9, T0 * 1e-9 + 1.2,
                                                          T0 * 1e-9 + 1.3], abs=1e-5)
    for name, systems in (("run-uav.tlog", [2, 2]), ("run-ugv.tlog", [1])):
        conn = mavutil.mavlogfile(str(tmp_path / name))
        try:
            per_vehicle = []
            while (m := conn.recv_match(blocking=False)) is not None:
                per_vehicle.append(m.get_srcSystem())
        finally:
            conn.close()
        assert per_vehicle == systems, name


@pytest.mark.parametrize(("name", "mode", "listen", "connect"), [
    ("peer", "peer", ["tcp/127.0.0.1:0"], ["tcp/127.0.0.1:7447"]),
    ("client", "client", [], ["tcp/zenoh-router:7447"]),
    ("router", "router", ["tcp/0.0.0.0:7447"], []),
])
def test_zenoh_configs_parse_with_the_project_defaults(name: str, mode: str, listen: list[str],
                                                       connect: list[str]) -> None:
    conf = zenoh.Config.from_file(str(COMPOSE / "zenoh" / f"{name}.json5"))
    def get(path: str) -> object:
        return json.loads(conf.get_json(path))
    assert get("mode") == mode
    assert get("listen/endpoints") == listen
    assert get("connect/endpoints") == connect
    assert get("scouting/multicast/enabled") is False
    assert get("transport/link/tx/lease") == 1000


def test_compose_file_names_the_services_the_router_image_and_the_client_config() -> None:
    text = (COMPOSE / "docker-compose.yml").read_text()
    for service in ("zenoh-router", "world-sim", "uav-observer", "ugv-planner", "recorder"):
        assert f"\n  {service}:\n" in text
    assert "image: eclipse/zenoh:1.10.2" in text
    assert text.count('"/zenoh/client.json5"') == 4
    for script in ('"world-sim"', '"uav-observer"', '"ugv-planner"', '"cosim", "record"'):
        assert f"command: [{script}" in text
    assert "FROM python:3.11-slim" in (COMPOSE / "Dockerfile").read_text()


FLEET = fleet_toml("fleet-two", seed=1, ugvs="ab", uavs=(Drone("west", (5.0, 5.0)),))


def test_a_fleet_learnt_after_the_start_gets_a_tlog_and_a_pose_channel_per_vehicle(
        tmp_path: Path) -> None:
    from protocol.scenario import load_scenario

    scenario = load_scenario(write_fleet(tmp_path, FLEET, "fleet.toml"))
    tlog = tmp_path / "run.tlog"
    rec = McapRecorder(tmp_path / "run.mcap", KEYS, tlog)
    assert (tmp_path / "run-ugv.tlog").exists()  # a one-vehicle run's, until told otherwise
    rec.add_scenario(scenario, T0)
    b, west = KEYS.of_vehicles("b"), KEYS.of_vehicles("", "west")
    pose = VehicleState(1.5, -2.0, 0.0, 0.5, 0.25, 0.0, 0.3)
    rec.write(b.ugv_telemetry, MavlinkWriter(3, 1).local_position(pose, 1.2), T0)
    rec.write(west.uav_mavlink, MavlinkWriter(2, 1).local_position(pose, 1.2), T0)
    rec.write(KEYS.world_truth, encode(truth(12)), T0)  # its ugv/uav: the first of each only
    rec.close()
    assert sorted(p.name for p in tmp_path.glob("*.tlog")) == [
        "run-uav-west.tlog", "run-ugv-a.tlog", "run-ugv-b.tlog", "run.tlog"]
    assert (tmp_path / "run-ugv-a.tlog").stat().st_size == 0
    frame = MavlinkWriter(3, 1).local_position(pose, 1.2)
    assert (tmp_path / "run-ugv-b.tlog").read_bytes()[8:] == frame
    topics = {topic: (encoding, at) for topic, encoding, _, at, _ in read_all(
        tmp_path / "run.mcap")}
    assert topics[b.ugv_telemetry][0] == "mavlink2"
    assert topics["/ugv/b/pose"] == ("protobuf", 1_200_000_000)
    assert topics["/uav/west/footprint"][0] == "protobuf"
    assert "/ugv/a/pose" not in topics
    assert topics["/world/scene"][0] == "protobuf"
    assert "/ugv/path" not in topics
    assert "/metrics" not in topics
