"""The robot's observer shell (``uav-observer --platform ugv``) frame by frame, no network.

The inboxes are fed by hand as Zenoh callbacks would feed them: lockstep answers frame k
only when its truth, the UGV's telemetry and (fused) the drone's list of frame k are all
in, with the same list as the in-process perception; a frame sent again goes out again.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from protocol.codec import decode, encode
from protocol.keys import RunKeys
from protocol.mavlink import UGV_SYSTEM, MavlinkWriter, as_received
from protocol.messages import ObstacleTruth, TrackList, VehicleState, WorldTruth
from protocol.scenario import Scenario, with_overrides
from protocol.shell.session import Received
from uav_observer.onboard import UgvPerception
from uav_observer.shell.ugv_side import UgvObserverShell

KEYS = RunKeys("t")
FUSED = with_overrides(Scenario(), {"onboard.platforms": "fused"})
UGV = VehicleState(5.0, 5.0, yaw=0.3)
OBSTACLES = (ObstacleTruth(1, 7.0, 5.0, 0.5, 0.0, 0.25),)


def _shell(scenario: Scenario) -> UgvObserverShell:
    session: Any = None  # step() never touches the session
    return UgvObserverShell(session, scenario, KEYS, threading.Event(),
                            logging.getLogger("test"))


def _truth(tick: int) -> WorldTruth:
    return WorldTruth(tick, tick * 0.1, 0, OBSTACLES, UGV, VehicleState(5.0, 5.0, -12.0))


def _telemetry(tick: int) -> Received:
    w = MavlinkWriter(UGV_SYSTEM, 1)
    t = tick * 0.1
    return Received(KEYS.ugv_telemetry, w.local_position(UGV, t) + w.attitude(UGV, t))


def _drone(tick: int) -> TrackList:
    return TrackList(tick, tick * 0.1, 0, ())


def test_a_fused_frame_waits_for_its_pose_and_the_drones_list() -> None:
    shell = _shell(FUSED)
    shell.truths.put(Received(KEYS.world_truth, encode(_truth(0))))
    assert shell.step() == []  # no pose yet
    shell.poses.put(_telemetry(0))
    assert shell.step() == []  # no drone list of frame 0 yet
    shell.drone_inbox.put(Received(KEYS.uav_tracks, encode(_drone(0))))
    out = shell.step()
    twin = UgvPerception(FUSED)
    for tick in range(1, 6):
        shell.truths.put(Received(KEYS.world_truth, encode(_truth(tick))))
        shell.poses.put(_telemetry(tick))
        shell.drone_inbox.put(Received(KEYS.uav_tracks, encode(_drone(tick))))
        out += shell.step()
    assert len(out) == 6
    for tick, payload in enumerate(out):
        want = twin.update(_drone(tick), OBSTACLES, as_received(UGV), tick, tick * 0.1)
        got = decode(payload, TrackList)
        assert (got.tick, got.tracks, got.blind) == (want.tick, want.tracks, want.blind)
    assert got.tracks  # the onboard sensor has seen the obstacle by then


def test_onboard_needs_no_drone_list_and_a_repeated_frame_goes_out_again() -> None:
    shell = _shell(with_overrides(Scenario(), {"onboard.platforms": "onboard"}))
    shell.poses.put(_telemetry(0))
    shell.truths.put(Received(KEYS.world_truth, encode(_truth(0))))
    first = shell.step()
    assert len(first) == 1
    shell.truths.put(Received(KEYS.world_truth, encode(_truth(0))))
    assert shell.step() == first  # the same payload, not sensed twice
    assert shell.counts["repeated_truths"] == 1
    assert shell.counts["track_lists"] == 1
