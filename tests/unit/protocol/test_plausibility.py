"""Plausibility before trust: genuine motion always passes, any jump past the bound fails."""

from __future__ import annotations

import math
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from protocol.messages import Track, TrackList, VehicleState
from protocol.plausibility import (
    implausible_telemetry,
    implausible_tracks,
    obstacle_limits,
    ugv_limits,
)
from protocol.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
UGV, OBSTACLES = ugv_limits(PAPER), obstacle_limits(PAPER)
DT = PAPER.map.dt
COV = (0.01, 0, 0, 0, 0, 0.01, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0)

coordinate = st.floats(-50.0, 50.0)
heading = st.floats(0.0, 2 * math.pi)
ticks = st.integers(1, 20)
"""Frames between two lists or realtime frames: within what realtime may skip (2 s)."""


def moved(x: float, y: float, angle: float, distance: float) -> tuple[float, float]:
    return x + distance * math.cos(angle), y + distance * math.sin(angle)


@given(coordinate, coordinate, heading, st.floats(0.0, 1.0), ticks, st.integers(0, 1000))
def test_telemetry_within_the_speed_limit_always_passes(
        x: float, y: float, angle: float, fraction: float, steps: int, tick: int) -> None:
    nx, ny = moved(x, y, angle, fraction * UGV.max_speed * steps * DT)
    limits = ugv_limits(with_overrides(PAPER, {"timing.mode": "realtime"}))
    assert implausible_telemetry(limits, (tick, VehicleState(x, y)), tick + steps,
                                 VehicleState(nx, ny)) is None
    assert implausible_telemetry(UGV, (tick, VehicleState(x, y)), tick + 1,
                                 VehicleState(*moved(x, y, angle, fraction * 2.0 * DT))) is None


@given(coordinate, coordinate, heading, st.floats(1e-3, 100.0), ticks)
def test_telemetry_beyond_the_bound_is_rejected(
        x: float, y: float, angle: float, excess: float, steps: int) -> None:
    bound = UGV.max_speed * steps * DT + UGV.allowance
    nx, ny = moved(x, y, angle, bound + excess)
    why = implausible_telemetry(UGV, (7, VehicleState(x, y)), 7 + steps, VehicleState(nx, ny))
    assert why is not None
    assert "telemetry tick" in why


def test_telemetry_early_at_the_goal_is_rejected() -> None:
    # 1.5 s ahead, at the goal 10 m away: 3 m is as far as 2 m/s goes in 1.5 s
    why = implausible_telemetry(UGV, (20, VehicleState(2.0, 2.0)), 35, VehicleState(10.0, 10.0))
    assert why is not None
    # 1.5 s ahead and near enough to be reachable: lockstep's clock does not skip frames
    near = implausible_telemetry(UGV, (20, VehicleState(9.0, 9.0)), 35, VehicleState(10.0, 10.0))
    assert near is not None
    assert "jumped" in near


def track_list(tick: int, *tracks: Track) -> TrackList:
    return TrackList(tick, tick * DT, 0, tracks, source_tick=tick)


@given(coordinate, coordinate, heading, st.floats(0.0, 1.0), ticks)
def test_tracks_within_the_obstacles_limits_always_pass(
        x: float, y: float, angle: float, fraction: float, steps: int) -> None:
    nx, ny = moved(x, y, angle, fraction * OBSTACLES.max_speed * steps * DT)
    last = track_list(10, Track(3, x, y, 0.0, 0.0, COV, 0.25))
    new = track_list(10 + steps, Track(3, nx, ny, 0.0, 0.0, COV, 0.25),
                     Track(4, -x, -y, 0.0, 0.0, COV, 0.25))  # a new track: anywhere
    assert implausible_tracks(OBSTACLES, last, new, 10 + steps) is None


@given(coordinate, coordinate, heading, st.floats(1e-3, 100.0), ticks,
       st.floats(0.0, 1e9))
def test_a_track_jumping_beyond_the_bound_is_rejected(
        x: float, y: float, angle: float, excess: float, steps: int, claimed: float) -> None:
    # whatever variance a list claims, it buys at most the tracker's own bound
    cov = (claimed, 0, 0, 0, 0, claimed) + (0.0,) * 10
    spread = 2 * 6.0 * math.sqrt(min(claimed, OBSTACLES.max_variance))
    bound = OBSTACLES.max_speed * steps * DT + OBSTACLES.allowance + spread
    nx, ny = moved(x, y, angle, bound + excess)
    last = track_list(10, Track(3, x, y, 0.0, 0.0, cov, 0.25))
    new = track_list(10 + steps, Track(3, nx, ny, 0.0, 0.0, cov, 0.25))
    why = implausible_tracks(OBSTACLES, last, new, 10 + steps)
    assert why is not None
    assert "track 3" in why


@given(coordinate, coordinate, heading, st.floats(0.05, 0.95), ticks,
       st.floats(1e-4, 1.0))
def test_a_track_beyond_the_speed_bound_but_within_its_spread_passes(
        x: float, y: float, angle: float, fraction: float, steps: int, claimed: float) -> None:
    # past V dt + allowance, short of it plus the two lists' 6 sigma each: an update
    # pulled the estimate that far, and it is believed
    cov = (claimed, 0, 0, 0, 0, claimed) + (0.0,) * 10
    spread = 2 * 6.0 * math.sqrt(min(claimed, OBSTACLES.max_variance))
    reach = OBSTACLES.max_speed * steps * DT + OBSTACLES.allowance
    nx, ny = moved(x, y, angle, reach + fraction * spread)
    last = track_list(10, Track(3, x, y, 0.0, 0.0, cov, 0.25))
    new = track_list(10 + steps, Track(3, nx, ny, 0.0, 0.0, cov, 0.25))
    assert implausible_tracks(OBSTACLES, last, new, 10 + steps) is None
    # and without the claimed variance the same jump is not
    bare = track_list(10 + steps, Track(3, nx, ny, 0.0, 0.0, (0.0,) * 16, 0.25))
    assert implausible_tracks(OBSTACLES, track_list(10, Track(3, x, y, 0.0, 0.0, (0.0,) * 16,
                                                             0.25)), bare, 10 + steps)


@given(st.integers(0, 100), st.integers(1, 100))
def test_an_older_list_is_rejected(last_tick: int, back: int) -> None:
    last = track_list(last_tick)
    assert implausible_tracks(OBSTACLES, last, track_list(last_tick - back), None) is not None


@given(st.integers(0, 100), st.integers(1, 50))
def test_a_list_repeating_its_sensor_frame_is_believed_a_different_one_is_not(
        source: int, later: int) -> None:
    # an observer publishes every frame: between sensor frames (and while blind, with no
    # tracks at all) it repeats the last sensor frame's list under the new frame's tick
    genuine = Track(3, 1.0, 2.0, 0.5, 0.0, COV, 0.25)
    last = track_list(source, genuine)
    again = TrackList(source + later, (source + later) * DT, 0, (genuine,), source_tick=source)
    assert implausible_tracks(OBSTACLES, last, again, source + later) is None
    phantom = Track(99, 4.0, 4.0, 0.0, 0.0, COV, 0.25)
    forged = TrackList(source + later, (source + later) * DT, 0, (genuine, phantom),
                       source_tick=source)
    why = implausible_tracks(OBSTACLES, last, forged, source + later)
    assert why is not None
    assert "second, different" in why
    assert implausible_tracks(OBSTACLES, track_list(0), track_list(0), 0) is None  # blind


@given(st.integers(0, 100), st.integers(2, 1000))
def test_a_list_from_the_future_is_rejected(clock: int, ahead: int) -> None:
    assert implausible_tracks(OBSTACLES, None, track_list(clock + ahead), clock) is not None
    assert implausible_tracks(OBSTACLES, None, track_list(clock + 1), clock) is None


def test_genuine_episodes_pass_every_frame() -> None:
    from compose.run.inprocess import run_episode

    for name, seed in (("patrol", 1), ("paper", 2), ("follow-camera", 3)):
        scenario = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / f"{name}.toml"),
                                  {"seed": seed})
        recording = run_episode(scenario, record=True).recording
        assert recording is not None
        limits, last = obstacle_limits(scenario), None
        for tracks in recording.tracks:
            assert implausible_tracks(limits, last, tracks, tracks.source_tick) is None
            last = tracks
        own, believed = ugv_limits(scenario), None
        for truth in recording.truths:
            assert implausible_telemetry(own, believed, truth.tick, truth.ugv) is None
            believed = (truth.tick, truth.ugv)
