"""A plain Cyclone DDS participant, standing in for a ROS 2 node, against a real run.

The participant declares the ROS 2 types itself (ros2_types.py, from the ``.msg``
definitions, not the project's ``ros2_bridge.msgs``), as a node on rmw_cyclonedds sees them:
``pkg::msg::dds_::Name_`` on ``rt/<topic>``. Discovery is pinned to loopback without
multicast (CYCLONEDDS_URI, inherited by the bridge) and every test has its own domain.
"""

# no ``from __future__ import annotations``: cyclonedds resolves field types at run time

import math
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from mcap.reader import make_reader

from compose.record.replay import read_recording
from compose.run.inprocess import run_episode
from compose.run.launcher import up
from protocol.codec import decode
from protocol.maps import OccupancyMap, unpack_cells
from protocol.scenario import load_scenario, with_overrides
from tests.integration.ros2_types import (
    RELIABLE,
    Clock,
    Detection3DArray,
    OccupancyGrid,
    Odometry,
    PoseStamped,
    TFMessage,
    Time,
    Twist,
    Vector3,
    loopback_domain,
)

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")


def ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def sim_ns(t: float) -> int:
    return round(t * 1e9)


@pytest.fixture
def domain(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> int:
    """A DDS domain of this test's own, discovered on loopback only."""
    return loopback_domain(tmp_path, monkeypatch)


class Node:
    """The stand-in ROS 2 node: readers of the bridge's topics, a /cmd_vel writer."""

    def __init__(self, domain: int) -> None:
        self.participant = DomainParticipant(domain)
        keep = Qos(RELIABLE, Policy.History.KeepLast(100_000))
        self.readers: dict[str, DataReader[Any]] = {}
        for name, kind in (("rt/clock", Clock), ("rt/tf", TFMessage), ("rt/ugv/odom", Odometry),
                           ("rt/uav/pose", PoseStamped), ("rt/uav/tracks", Detection3DArray)):
            self.readers[name] = DataReader(self.participant,
                                            Topic(self.participant, name, kind), qos=keep)
        static = Qos(RELIABLE, Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
        self.readers["rt/tf_static"] = DataReader(
            self.participant, Topic(self.participant, "rt/tf_static", TFMessage), qos=static)
        # every version of the map, and the last one even when matched late
        maps = Qos(RELIABLE, Policy.Durability.TransientLocal, Policy.History.KeepLast(1000))
        self.readers["rt/map"] = DataReader(
            self.participant, Topic(self.participant, "rt/map", OccupancyGrid), qos=maps)
        self.cmd_vel = DataWriter(self.participant, Topic(self.participant, "rt/cmd_vel", Twist),
                                  qos=Qos(RELIABLE, Policy.History.KeepLast(10)))
        self.received: dict[str, list[Any]] = {name: [] for name in self.readers}

    def take_all(self) -> None:
        for name, reader in self.readers.items():
            self.received[name] += reader.take(N=100_000)


def test_a_dds_node_sees_odometry_and_tracks_frame_for_frame(
        domain: int, run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    scenario = with_overrides(PAPER, {"seed": 2, "sensor.perception": "tracker"})
    twin = run_episode(scenario, record=True)
    assert twin.recording is not None
    node = Node(domain)
    show_logs(tmp_path)
    mcap = tmp_path / "run.mcap"

    result = up(scenario, run_name, record=str(mcap), status=None, log_dir=tmp_path,
                ros2=["--domain", str(domain), "--wait-readers", "1"])
    node.take_all()

    _, recorded = read_recording(mcap)
    assert result.outcome == twin.outcome
    # the bridge is a listener: the run equals its in-process twin, bit for bit
    assert [(t.tick, t.ugv.x, t.ugv.y) for t in recorded.truths] == [
        (t.tick, t.ugv.x, t.ugv.y) for t in twin.recording.truths]
    odom = node.received["rt/ugv/odom"]
    assert [ns(o.header.stamp) for o in odom] == [sim_ns(t.t) for t in recorded.truths]
    for o, truth in zip(odom, recorded.truths, strict=True):
        assert (o.header.frame_id, o.child_frame_id) == ("odom", "base_link")
        p, q = o.pose.pose.position, o.pose.pose.orientation
        assert (p.x, p.y) == (truth.ugv.y, truth.ugv.x)  # ENU from NED
        assert math.isclose(2 * math.atan2(q.z, q.w), math.pi / 2 - truth.ugv.yaw,
                            abs_tol=1e-9)
    tracks = node.received["rt/uav/tracks"]
    assert [ns(d.header.stamp) for d in tracks] == [sim_ns(t.t) for t in recorded.tracks]
    for array_, track_list in zip(tracks, recorded.tracks, strict=True):
        assert [d.id for d in array_.detections] == [str(t.id) for t in track_list.tracks]
        for d, track in zip(array_.detections, track_list.tracks, strict=True):
            pose = d.results[0].pose
            assert (pose.pose.position.x, pose.pose.position.y) == (track.y, track.x)
            assert (pose.covariance[0], pose.covariance[7]) == (track.covariance[5],
                                                                track.covariance[0])
    assert sum(len(d.detections) for d in tracks) > 0
    assert [ns(c.clock) for c in node.received["rt/clock"]] == [
        sim_ns(t.t) for t in recorded.truths]
    assert [len(m.transforms) for m in node.received["rt/tf"]] == [2] * len(recorded.truths)
    static = node.received["rt/tf_static"]
    assert [(s.header.frame_id, s.child_frame_id) for s in static[0].transforms] == [
        ("map", "odom")]
    assert node.received["rt/map"] == []  # no terrain, no map
    bridge = log_counts((tmp_path / "ros2_bridge.log").read_text())
    assert bridge["frames"] == len(recorded.truths)
    assert bridge["dropped"] == bridge["inbox_overflows"] == bridge["maps"] == 0


def recorded_maps(mcap: Path) -> dict[int, OccupancyMap]:
    """The drone's maps as the recorder wrote them (its raw ``uav/map`` channel), by
    version."""
    maps: dict[int, OccupancyMap] = {}
    with mcap.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            # the raw key's topic is cosim/<run>/uav/map; "/uav/map" is the Foxglove grid
            if channel.topic.endswith("/uav/map") and channel.topic != "/uav/map":
                occupancy = decode(message.data, OccupancyMap)
                maps.setdefault(occupancy.version, occupancy)
    return maps


def expected_cells(occupancy: OccupancyMap) -> list[int]:
    shape = tuple(occupancy.shape)
    occupied = unpack_cells(occupancy.occupied, shape).ravel().tolist()
    known = unpack_cells(occupancy.known, shape).ravel().tolist()
    return [(100 if o else 0) if k else -1 for o, k in zip(occupied, known, strict=True)]


def test_the_drones_map_arrives_on_map_cell_for_cell(
        domain: int, run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    forest = load_scenario(ROOT / "compose" / "scenarios" / "forest.toml")
    scenario = with_overrides(forest, {"uav.mode": "survey", "map.timeout_per_metre": 0.5})
    node = Node(domain)
    show_logs(tmp_path)
    mcap = tmp_path / "run.mcap"

    up(scenario, run_name, record=str(mcap), status=None, log_dir=tmp_path,
       ros2=["--domain", str(domain), "--wait-readers", "1"])
    node.take_all()

    maps = recorded_maps(mcap)
    grids = node.received["rt/map"]
    assert len(maps) >= 2
    versions = sorted(maps)
    # one grid per new version, in order, the newest last (a late reader gets it too)
    assert len(grids) <= len(maps)
    assert [ns(g.header.stamp) for g in grids] == [
        sim_ns(maps[v].t) for v in versions[len(versions) - len(grids):]]
    for grid in grids:
        occupancy = next(m for m in maps.values() if sim_ns(m.t) == ns(grid.header.stamp))
        rows, cols = occupancy.shape
        assert (grid.info.height, grid.info.width) == (rows, cols)
        assert grid.info.resolution == occupancy.resolution
        assert (grid.info.origin.position.x, grid.info.origin.position.y) == (
            occupancy.origin[1], occupancy.origin[0])  # ENU from NED
        assert grid.header.frame_id == "map"
        assert list(grid.data) == expected_cells(occupancy)
    last = list(grids[-1].data)
    assert last.count(100) > 0
    assert last.count(0) > 0
    bridge = log_counts((tmp_path / "ros2_bridge.log").read_text())
    assert bridge["maps"] == len(maps)
    assert bridge["dropped"] == 0


def test_cmd_vel_drives_the_rover_and_bad_twists_are_not_obeyed(
        domain: int, run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    # the goal 3 m north of the start, straight ahead of the rover's initial heading; in
    # real time, as a controller writing at 20 Hz of wall clock runs (in lockstep the
    # world outruns it, and each twist is held for 0.5 s of simulated time only)
    scenario = with_overrides(PAPER, {"obstacles.count": 0, "waypoints": [[3.0, 0.0]],
                                      "timing.mode": "realtime"})
    node = Node(domain)
    show_logs(tmp_path)
    stop = threading.Event()
    bad = [Twist(linear=Vector3(x=math.nan)), Twist(angular=Vector3(z=math.inf))] * 3

    def drive() -> None:
        while not node.cmd_vel.get_matched_subscriptions() and not stop.wait(0.01):
            pass  # the bad twists go to the bridge, not into a volatile void
        while not stop.wait(0.05):  # a controller's 20 Hz
            node.cmd_vel.write(bad.pop() if bad else Twist(linear=Vector3(x=1.0)))

    driver = threading.Thread(target=drive)
    driver.start()
    try:
        result = up(scenario, run_name, status=None, log_dir=tmp_path, planner=False,
                    ros2=["--domain", str(domain), "--command"])
    finally:
        stop.set()
        driver.join()
    node.take_all()

    assert result.outcome == "success"
    assert "ugv_planner" not in result.exit_codes
    first, last = result.collector.truths[0].ugv, result.collector.truths[-1].ugv
    assert math.hypot(last.x - first.x, last.y - first.y) >= 1.0
    odom = node.received["rt/ugv/odom"]
    assert odom[-1].pose.pose.position.y - odom[0].pose.pose.position.y >= 1.0  # ENU north
    bridge = log_counts((tmp_path / "ros2_bridge.log").read_text())
    world = log_counts((tmp_path / "world_sim.log").read_text())
    assert bridge["cmd_vel_rejected"] == 6
    # one setpoint per frame; the last answers the final frame, after the goal
    assert bridge["setpoints"] == world["setpoints"] + 1 == len(result.collector.truths)
    assert world["rejected_setpoints"] == world["forged"] == 0
