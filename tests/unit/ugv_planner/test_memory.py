"""Observation memory (Sec. II-A: the last four observations in the critical area)."""

from __future__ import annotations

import math

import pytest

from protocol.messages import Track, TrackStatus
from ugv_planner.memory import MEMORY_LENGTH, observe, update_memory

CRITICAL = 3.0


def _track(track_id: int, x: float, y: float,
           status: TrackStatus = TrackStatus.CONFIRMED) -> Track:
    return Track(track_id, x, y, 0.5, -0.5, (0.0,) * 16, 0.25, status)


def test_observation_is_r_phi_from_robot() -> None:
    obs = observe(_track(1, 2.0, 3.0), (1.0, 1.0), 0.4)
    assert obs.r == pytest.approx(math.sqrt(5.0))
    assert obs.phi == pytest.approx(math.atan2(2.0, 1.0))
    assert (obs.x, obs.y, obs.vx, obs.vy, obs.t) == (2.0, 3.0, 0.5, -0.5, 0.4)
    assert obs.robot_position == pytest.approx((1.0, 1.0))


def test_keeps_only_the_last_four() -> None:
    memory: dict[int, tuple] = {}
    for k in range(7):
        memory = update_memory(memory, [_track(1, 1.0 + 0.1 * k, 0.0)], (0.0, 0.0), 0.1 * k,
                               CRITICAL)
    history = memory[1]
    assert len(history) == MEMORY_LENGTH == 4
    assert [o.x for o in history] == pytest.approx([1.3, 1.4, 1.5, 1.6])


def test_only_inside_critical_area_is_stored() -> None:
    # r <= r_ca - r_obstacle = 2.75
    tracks = [_track(1, 2.75, 0.0), _track(2, 2.76, 0.0)]
    memory = update_memory({}, tracks, (0.0, 0.0), 0.0, CRITICAL)
    assert set(memory) == {1}


def test_ids_that_leave_are_forgotten() -> None:
    memory = update_memory({}, [_track(1, 1.0, 0.0), _track(2, 2.0, 0.0)], (0.0, 0.0), 0.0,
                           CRITICAL)
    memory = update_memory(memory, [_track(2, 5.0, 0.0)], (0.0, 0.0), 0.1, CRITICAL)
    assert memory == {}
    memory = update_memory(memory, [_track(1, 1.0, 0.0)], (0.0, 0.0), 0.2, CRITICAL)
    assert len(memory[1]) == 1  # back again: starts afresh


def test_tentative_tracks_are_ignored() -> None:
    memory = update_memory({}, [_track(1, 1.0, 0.0, TrackStatus.TENTATIVE)], (0.0, 0.0), 0.0,
                           CRITICAL)
    assert memory == {}


def test_same_time_replaces_last_and_input_is_not_mutated() -> None:
    first = update_memory({}, [_track(1, 1.0, 0.0)], (0.0, 0.0), 0.0, CRITICAL)
    again = update_memory(first, [_track(1, 1.2, 0.0)], (0.0, 0.0), 0.0, CRITICAL)
    assert len(again[1]) == 1
    assert again[1][0].x == 1.2
    assert first[1][0].x == 1.0


def test_measured_input_stores_the_raw_detection() -> None:
    track = Track(1, 1.0, 0.5, 0.0, 0.0, (0.0,) * 16, 0.25, measurement=(1.1, 0.4))
    state = update_memory({}, [track], (0.0, 0.0), 0.0, CRITICAL)[1][-1]
    raw = update_memory({}, [track], (0.0, 0.0), 0.0, CRITICAL, measured=True)[1][-1]
    assert (state.x, state.y) == (1.0, 0.5)
    assert (raw.x, raw.y) == (1.1, 0.4)
    assert raw.r == pytest.approx(math.hypot(1.1, 0.4))
    bare = Track(2, 1.0, 0.5, 0.0, 0.0, (0.0,) * 16, 0.25)  # ideal perception: no detection
    assert update_memory({}, [bare], (0.0, 0.0), 0.0, CRITICAL, measured=True)[2][-1].x == 1.0
