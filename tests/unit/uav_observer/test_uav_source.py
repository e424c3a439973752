"""The drone pose sources of uav_observer.shell.uav_source, and the shell's pose selection.

The .tlog tests replay a real ArduCopter flight (``$COSIM_REAL_TLOG``, by default from
``../shared/data/``, see its README);
they skip where it is absent. mavutil changes process-wide state (docs/stack-notes.md
M1-M3), so every test that touches it puts that state back.
"""

from __future__ import annotations

import bisect
import logging
import math
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from protocol.errors import CosimError
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkWriter
from protocol.messages import VehicleState, WorldTruth
from protocol.scenario import load_scenario
from protocol.shell.session import Inbox, Received
from uav_observer.process import POSE_WAIT, ObserverShell
from uav_observer.shell.uav_source import (
    FakeUavSource,
    MavlinkLinkSource,
    OriginShift,
    PoseSample,
    TlogUavSource,
    ZenohUavSource,
)

ROOT = Path(__file__).resolve().parents[3]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
DEADLINE = 10.0


@pytest.fixture(scope="module")
def mavutil_restored() -> Iterator[None]:
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("MAVLINK20", raising=False)  # restores whatever was there before
        mp.setattr(mavutil, "mavlink", mavutil.mavlink)
        mp.setattr(mavutil, "current_dialect", mavutil.current_dialect)
        yield


@pytest.fixture(scope="module")
def tlog(mavutil_restored: None, real_flight_log: Path) -> Path:
    return real_flight_log


@pytest.fixture(scope="module")
def replay(tlog: Path) -> TlogUavSource:
    return TlogUavSource(tlog)


@pytest.fixture(scope="module")
def raw_log(tlog: Path) -> dict[str, list[tuple[float, Any]]]:
    """The log read independently: (receive stamp, message) per type."""
    conn = mavutil.mavlink_connection(str(tlog), dialect="common")
    out: dict[str, list[tuple[float, Any]]] = {"LOCAL_POSITION_NED": [], "ATTITUDE": []}
    try:
        while (msg := conn.recv_match(type=list(out))) is not None:
            out[msg.get_type()].append((msg._timestamp, msg))
    finally:
        conn.close()
    return out


def newest_at(samples: list[tuple[float, Any]], stamp: float) -> Any:
    """The message of ``samples`` at or before ``stamp``."""
    index = bisect.bisect_right([s for s, _ in samples], stamp) - 1
    assert index >= 0
    return samples[index][1]


# ------------------------------------------------------------------ TlogUavSource on a real log

def test_the_logged_altitude_is_that_of_a_real_low_flight(replay: TlogUavSource) -> None:
    altitudes = [-p.z for p in replay.poses]
    # the README: up to about 20 m above ground; on the ground the EKF drifts a few metres
    assert all(-5.0 <= a <= 25.0 for a in altitudes)
    assert 15.0 <= max(altitudes) <= 25.0
    assert min(altitudes) < 1.0  # it takes off from (and lands on) the ground
    assert 500.0 < replay.duration < 867.0  # poses span most of the ~867 s log


def test_the_replayed_pose_changes_over_time(replay: TlogUavSource) -> None:
    ground = {(round(p.x, 1), round(p.y, 1)) for p in replay.poses}
    assert len(ground) > 100
    first = replay.pose_at(0.0)
    farthest = max(math.hypot(p.x - first.x, p.y - first.y) for p in replay.poses)
    assert farthest > 50.0
    assert replay.pose_at(0.0) != replay.pose_at(60.0)


@pytest.mark.parametrize(("start_offset", "speed"), [(0.0, 1.0), (45.0, 1.0), (45.0, 4.0)])
def test_the_pose_at_sim_time_t_is_the_log_sample_at_or_before_it(
        tlog: Path, raw_log: dict[str, list[tuple[float, Any]]], start_offset: float,
        speed: float) -> None:
    source = TlogUavSource(tlog, speed, start_offset)
    positions, attitudes = raw_log["LOCAL_POSITION_NED"], raw_log["ATTITUDE"]
    log_start = positions[0][0]
    times = [0.0, 0.05, 1.3, 7.77, 30.0, 100.0]
    # right after a sample and just before the next one, where "held" matters
    stamp = positions[60][0]
    times += [(stamp - log_start - start_offset) / speed + d for d in (1e-3, -1e-3)]
    for t in (t for t in times if t >= 0.0):
        at = log_start + start_offset + speed * t
        position, attitude = newest_at(positions, at), newest_at(attitudes, at)
        pose = source.pose_at(t)
        assert (pose.x, pose.y, pose.z) == (position.x, position.y, position.z), t
        assert (pose.vx, pose.vy, pose.vz) == (position.vx, position.vy, position.vz), t
        assert pose.yaw == attitude.yaw, t


def test_poll_yields_untimed_samples_only_when_the_log_moves_on(tlog: Path) -> None:
    source = TlogUavSource(tlog, 1.0, 45.0)
    first = source.poll(0.0)
    assert first == [(None, source.pose_at(0.0))]
    assert source.poll(0.01) == []  # same log sample: held, nothing new
    later = source.poll(5.0)
    assert later == [(None, source.pose_at(5.0))]
    assert later[0][1] != first[0][1]
    beyond = source.duration  # past the log's end: its last pose, held
    assert source.poll(beyond) == [(None, source.poses[-1])]
    assert source.poll(beyond + 100.0) == []


def test_a_bad_replay_is_refused(tlog: Path, tmp_path: Path) -> None:
    with pytest.raises(CosimError, match="not a file"):
        TlogUavSource(tmp_path / "missing.tlog")
    with pytest.raises(CosimError, match="outside the log"):
        TlogUavSource(tlog, 1.0, 10_000.0)
    with pytest.raises(CosimError, match="positive"):
        TlogUavSource(tlog, 0.0)
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    with pytest.raises(CosimError, match="no LOCAL_POSITION_NED"):
        TlogUavSource(empty)


# ------------------------------------------------------------------ origin, Zenoh, live link

def pose(x: float, y: float, z: float = -12.0) -> VehicleState:
    return VehicleState(x, y, z)


def test_an_explicit_origin_translates_every_pose() -> None:
    inner = FakeUavSource([[(None, pose(1.0, 2.0))], [(None, pose(3.0, -1.0, -5.0))]])
    shifted = OriginShift(inner, (10.0, 20.0), hover_point=(5.0, 5.0))
    assert shifted.poll(0.0) == [(None, pose(11.0, 22.0))]
    assert shifted.poll(0.1) == [(None, pose(13.0, 19.0, -5.0))]


def test_the_auto_origin_puts_the_first_pose_on_the_hover_point() -> None:
    inner = FakeUavSource([[], [(None, pose(-0.5, 1.0))], [(None, pose(-2.5, 4.0))]])
    shifted = OriginShift(inner, None, hover_point=(5.0, 5.0))
    assert shifted.poll(0.0) == []
    assert shifted.poll(0.1) == [(None, pose(5.0, 5.0))]
    assert shifted.poll(0.2) == [(None, pose(3.0, 8.0))]


class ListInbox(Inbox):
    def __init__(self, items: list[Received]) -> None:
        super().__init__()
        self.items = items

    def drain(self) -> list[Received]:
        items, self.items = self.items, []
        return items


def test_the_zenoh_source_ticks_poses_by_time_boot_ms_and_counts_garbage() -> None:
    uav = MavlinkWriter(2, 1)
    state = VehicleState(5.0, 5.0, -12.0, yaw=0.5)
    frame = uav.local_position(state, 0.3) + uav.attitude(state, 0.3)
    source = ZenohUavSource(ListInbox([Received("k", frame), Received("k", b"garbage")]), 0.1)
    samples = source.poll(0.3)
    assert [tick for tick, _ in samples] == [3]
    assert samples[0][1].yaw == pytest.approx(0.5)
    assert source.dropped == 1


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def test_the_live_link_source_reads_a_drone_on_loopback_udp(mavutil_restored: None) -> None:
    port = free_udp_port()
    source = MavlinkLinkSource(f"udpin:127.0.0.1:{port}")
    drone = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=2,
                                       dialect="common")
    got: list[PoseSample] = []
    try:
        deadline = time.monotonic() + DEADLINE
        # udpin hears nothing before a first packet: keep sending until the source sees one
        while not any(p.yaw != 0.0 for _, p in got):
            assert time.monotonic() < deadline, "no pose over the loopback link"
            drone.mav.local_position_ned_send(1000, 1.5, -2.0, -11.0, 0.5, 0.0, 0.0)
            drone.mav.attitude_send(1000, 0.0, 0.0, 0.75, 0.0, 0.0, 0.0)
            threading.Event().wait(0.02)
            got += source.poll(0.0)
    finally:
        drone.close()
        source.close()
    assert all(tick is None for tick, _ in got)
    last = got[-1][1]
    assert (last.x, last.y, last.z, last.vx) == pytest.approx((1.5, -2.0, -11.0, 0.5))
    assert last.yaw == pytest.approx(0.75)
    assert source.dropped == 0


# ------------------------------------------------------------------ the shell's pose selection

def truth(tick: int) -> WorldTruth:
    return WorldTruth(tick, tick * 0.1, 0, (), VehicleState(0.0, 0.0), pose(5.0, 5.0))


def shell(source: FakeUavSource) -> ObserverShell:
    # the pose selection never touches the session
    return ObserverShell(None, PAPER, RunKeys("unit"), threading.Event(),  # type: ignore[arg-type]
                         logging.getLogger("test"), source)


def test_lockstep_with_a_real_source_uses_the_newest_pose_without_waiting() -> None:
    p1, p2, p3 = pose(1.0, 1.0), pose(2.0, 2.0), pose(3.0, 3.0)
    source = FakeUavSource([[(None, p1)], [], [(None, p2), (None, p3)]])
    observer = shell(source)
    chosen = []
    for tick in range(3):
        observer.pending.append((truth(tick), time.monotonic()))
        chosen += observer.ready(lockstep=True)
    assert chosen == [(truth(0), p1), (truth(1), p1), (truth(2), p3)]
    assert source.polled_at == [0.0, 0.1, 0.2]  # polled at each frame's own time
    assert observer.counts["pose_late"] == 0


def test_lockstep_with_the_simulated_uav_pairs_each_frame_with_its_own_pose() -> None:
    p0, p1, p2 = pose(0.0, 0.0), pose(1.0, 1.0), pose(2.0, 2.0)
    observer = shell(FakeUavSource([[(0, p0), (1, p1), (2, p2)]]))
    observer.pending += [(truth(0), time.monotonic()), (truth(1), time.monotonic())]
    assert observer.ready(lockstep=True) == [(truth(0), p0), (truth(1), p1)]


def test_lockstep_with_the_simulated_uav_waits_for_a_missing_pose_however_long() -> None:
    """A wall-clock bound would place the frame with another frame's pose after a stall."""
    p0, p1 = pose(0.0, 0.0), pose(1.0, 1.0)
    observer = shell(FakeUavSource([[(0, p0)], [], [], [(1, p1)]]))
    observer.pending.append((truth(1), time.monotonic()))
    assert observer.ready(lockstep=True) == []
    assert len(observer.pending) == 1
    observer.pending[0] = (truth(1), time.monotonic() - 20 * POSE_WAIT)
    assert observer.ready(lockstep=True) == []  # late, said once, still waiting
    assert observer.ready(lockstep=True) == []
    assert observer.counts["pose_late"] == 1
    assert observer.ready(lockstep=True) == [(truth(1), p1)]


def test_lockstep_a_frame_sent_again_is_not_processed_twice() -> None:
    observer = shell(FakeUavSource([]))
    observer.answered = (4, b"tracks of 4")
    assert observer._seen(3)
    assert observer._seen(4)
    assert observer.repeat  # the answered frame's list goes out again
    observer.pending.append((truth(5), time.monotonic()))
    assert observer._seen(5)
    assert not observer._seen(6)
    assert observer.counts["repeated_truths"] == 3


def test_no_frame_is_processed_before_the_first_pose() -> None:
    observer = shell(FakeUavSource([[], [(None, pose(1.0, 1.0))]]))
    observer.pending.append((truth(0), time.monotonic()))
    assert observer.ready(lockstep=True) == []
    assert observer.ready(lockstep=True) == [(truth(0), pose(1.0, 1.0))]


def test_realtime_processes_only_the_newest_frame_with_the_newest_pose() -> None:
    p0, p1 = pose(0.0, 0.0), pose(1.0, 1.0)
    source = FakeUavSource([[(None, p0), (None, p1)]])
    observer = shell(source)
    observer.pending += [(truth(k), time.monotonic()) for k in range(3)]
    assert observer.ready(lockstep=False) == [(truth(2), p1)]
    assert observer.pending == []
    assert source.polled_at == [0.2]


def test_a_frame_whose_pose_is_here_is_answered_on_the_arriving_sample_s_thread() -> None:
    from protocol.codec import encode

    observer = shell(FakeUavSource([[(0, pose(0.0, 0.0)), (1, pose(1.0, 1.0))]]))
    sent: list[bytes] = []
    observer._put = sent.append
    observer.inbox.direct = observer._direct
    observer.inbox.put(Received("truth", encode(truth(0))))
    assert len(sent) == 1  # answered without the loop
    assert observer.pending == []
    assert not observer.inbox.wait(0.0)
    with observer._busy.lock:  # the loop is at it: the sample waits for the loop, woken
        observer.inbox.put(Received("truth", encode(truth(1))))
    assert len(sent) == 1
    assert observer.inbox.wait(0.0)
    with observer._busy.lock:
        observer._step()
    assert len(sent) == 2
    assert observer.counts["track_lists"] == 2
