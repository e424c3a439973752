"""The planner's failsafe decision, every transition, with made-up wall times (no clock)."""

from __future__ import annotations

import dataclasses

import pytest

from protocol.scenario import TimingConfig
from ugv_planner.failsafe import (
    OBSERVER_GRACE,
    FailsafeConfig,
    FailsafeLatch,
    FailsafeReason,
    LatchChange,
    ObserverPresence,
    failsafe_reason,
    lockstep_wait_reason,
)

REALTIME = FailsafeConfig(lockstep=False, tracks_stale=0.5, telemetry_stale=0.4,
                          speed_factor=2.0, track_wait=1.5)
"""Ages count double: 0.5 simulated s of tracks are 0.25 wall s."""
LOCKSTEP = dataclasses.replace(REALTIME, lockstep=True)
NOW = 100.0


def test_the_config_comes_from_timing() -> None:
    timing = TimingConfig(mode="lockstep", speed_factor=3.0, lockstep_timeout=2.0,
                          tracks_stale=0.7, telemetry_stale=0.6)
    config = FailsafeConfig.from_timing(timing)
    assert config == FailsafeConfig(True, 0.7, 0.6, 3.0, 1.5, OBSERVER_GRACE)
    assert not FailsafeConfig.from_timing(dataclasses.replace(timing, mode="realtime")).lockstep


# ------------------------------------------------------------------ realtime

def test_realtime_plans_on_fresh_tracks_and_telemetry() -> None:
    assert failsafe_reason(NOW, NOW - 0.2, NOW - 0.1, False, REALTIME) is None


@pytest.mark.parametrize(("tracks", "expected"), [
    (NOW - 0.24, None),                          # 0.48 simulated s: still fresh
    (NOW - 0.26, FailsafeReason.TRACKS_STALE),   # 0.52 simulated s
    (None, FailsafeReason.TRACKS_STALE),         # none ever came
])
def test_realtime_tracks_go_stale_in_simulated_seconds(tracks: float | None,
                                                       expected: FailsafeReason | None) -> None:
    assert failsafe_reason(NOW, tracks, NOW, False, REALTIME) == expected


def test_realtime_stale_telemetry_stops_even_with_fresh_tracks() -> None:
    assert failsafe_reason(NOW, NOW, NOW - 0.19, False, REALTIME) is None  # 0.38 s of 0.4
    assert failsafe_reason(NOW, NOW, NOW - 0.21, False, REALTIME) == (
        FailsafeReason.TELEMETRY_STALE)


def test_realtime_order_vehicle_then_telemetry_then_observer_then_tracks() -> None:
    everything_wrong = (NOW, None, NOW - 10.0, True, REALTIME)
    assert failsafe_reason(*everything_wrong, vehicle_lost=True) == FailsafeReason.VEHICLE_LOST
    assert failsafe_reason(*everything_wrong) == FailsafeReason.TELEMETRY_STALE
    assert failsafe_reason(NOW, None, NOW, True, REALTIME) == FailsafeReason.OBSERVER_LOST
    assert failsafe_reason(NOW, None, NOW, False, REALTIME) == FailsafeReason.TRACKS_STALE


# ------------------------------------------------------------------ lockstep

def test_lockstep_plans_whenever_the_frames_tracks_are_there() -> None:
    # stale by realtime's bounds, lost observer: the frame's own tracks still decide
    assert failsafe_reason(NOW, NOW - 9.0, NOW - 9.0, True, LOCKSTEP) is None


@pytest.mark.parametrize(("telemetry", "lost"), [
    (NOW - 1.49, False), (NOW - 1.51, False), (NOW - 60.0, False), (NOW, True),
    (NOW - 60.0, True)])
def test_lockstep_never_stops_for_a_wall_clock_wait(telemetry: float, lost: bool) -> None:
    """A stalled observer (its token drops at the link lease) costs time, not a stop."""
    assert failsafe_reason(NOW, None, telemetry, lost, LOCKSTEP) is None


def test_lockstep_says_why_it_waits() -> None:
    assert lockstep_wait_reason(NOW, NOW - 1.49, False, LOCKSTEP) is None
    assert lockstep_wait_reason(NOW, NOW - 1.51, False, LOCKSTEP) == FailsafeReason.TRACKS_STALE
    assert lockstep_wait_reason(NOW, NOW, True, LOCKSTEP) == FailsafeReason.OBSERVER_LOST


def test_lockstep_ignores_the_vehicle_heartbeat_and_telemetry_age() -> None:
    assert failsafe_reason(NOW, NOW, NOW - 9.0, False, LOCKSTEP, vehicle_lost=True) is None


# ------------------------------------------------------------------ the observer

def test_a_never_seen_observer_is_waited_for_within_the_grace() -> None:
    presence = ObserverPresence().update(alive=False, now=NOW)
    assert presence == ObserverPresence(seen=False, first_frame_at=NOW)
    assert not presence.lost(False, NOW + OBSERVER_GRACE - 0.01, OBSERVER_GRACE)
    assert presence.lost(False, NOW + OBSERVER_GRACE + 0.01, OBSERVER_GRACE)


def test_an_observer_seen_once_is_lost_as_soon_as_its_token_goes() -> None:
    presence = ObserverPresence().update(alive=True, now=NOW)
    assert not presence.lost(True, NOW, OBSERVER_GRACE)
    presence = presence.update(alive=False, now=NOW + 0.1)
    assert presence.seen
    assert presence.first_frame_at == NOW  # the first frame stays
    assert presence.lost(False, NOW + 0.1, OBSERVER_GRACE)


def test_a_returning_observer_is_no_longer_lost() -> None:
    presence = ObserverPresence(seen=True, first_frame_at=NOW).update(alive=True, now=NOW + 5)
    assert not presence.lost(True, NOW + 5, OBSERVER_GRACE)


def test_before_the_first_frame_nothing_is_lost() -> None:
    assert not ObserverPresence().lost(False, NOW, OBSERVER_GRACE)


# ------------------------------------------------------------------ the latch

def test_the_latch_enters_changes_holds_and_clears() -> None:
    latch, change = FailsafeLatch().step("")
    assert (latch.reason, change) == ("", LatchChange.NONE)  # planning, planning
    latch, change = latch.step(FailsafeReason.TRACKS_STALE)
    assert (latch.reason, change) == ("tracks stale", LatchChange.ENTERED)
    latch, change = latch.step(FailsafeReason.TRACKS_STALE)
    assert (latch.reason, change) == ("tracks stale", LatchChange.NONE)  # logged once
    latch, change = latch.step(FailsafeReason.OBSERVER_LOST)
    assert (latch.reason, change) == ("observer lost", LatchChange.ENTERED)
    latch, change = latch.step("")
    assert (latch.reason, change) == ("", LatchChange.CLEARED)


def test_a_blind_list_holds_the_robot_only_when_asked() -> None:
    from protocol.messages import TrackList
    from protocol.scenario import PlannerConfig
    from ugv_planner.failsafe import held_while_blind

    blind, seeing = TrackList(0, 0.0, 0, (), blind=True), TrackList(0, 0.0, 0, ())
    assert not held_while_blind(PlannerConfig(), blind)  # default: plan on it
    waiting = PlannerConfig(wait_while_blind=True)
    assert held_while_blind(waiting, blind)
    assert not held_while_blind(waiting, seeing)
