"""Plausibility before trust: motion a vehicle or an obstacle cannot make is not believed.

An unsecured run lets anyone publish telemetry and track lists, and a forger can copy the
MAVLink ids and even the Zenoh ``source_info`` of the genuine sender. What a forger cannot
easily copy is physics: between two frames believed Δt apart a body moves at most

    d <= V Δt + allowance                                    (V: the scenario's speed limit)

where the allowance covers the receiver's view of the position (float32 telemetry, the
tracker's position uncertainty). A frame is also not believed when its time runs backwards
or repeats with other content, or jumps ahead of the clock of the run (world_sim's
telemetry, for track lists). Pure functions of the last believed frame and the new one:
the planner's shell keeps the state and counts the rejections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocol.messages import TrackList, VehicleState
from protocol.scenario import Scenario

__all__ = [
    "MotionLimits",
    "Verdict",
    "implausible_telemetry",
    "implausible_tracks",
    "obstacle_limits",
    "ugv_limits",
]

TELEMETRY_ALLOWANCE = 0.05
"""Metres of slack on the UGV's own telemetry: float32 positions on the wire (a few µm at
these map sizes) and the rounding of ``time_boot_ms`` to the frame."""
TRACK_SIGMAS = 6.0
"""Track positions may move this many standard deviations of their estimate (both
lists' together) beyond the speed limit: a Kalman update pulls the estimate towards a
detection inside the gate (99 % is 3.03 σ), a coasting track's estimate jumps further."""
DETECTION_SIGMAS = 6.0
"""Ideal or external tracks carry no covariance: this many sensor σ of slack."""

REALTIME_GAP = 2.0
"""Seconds of frames realtime telemetry may skip (a loaded host drops some); lockstep's
frames are contiguous, so there the next frame is the only one believed ahead."""

Verdict = str | None
"""Why a frame is not believed (one line for the log), or None: believe it."""


@dataclass(frozen=True, slots=True)
class MotionLimits:
    """How far a body may move between two frames: ``max_speed Δt + allowance``."""

    max_speed: float
    """m/s."""
    allowance: float
    """m, on every step."""
    dt: float
    """s per tick."""
    max_variance: float = 0.0
    """m²: the largest position variance a track may claim (the tracker deletes beyond)."""
    max_gap: int = 0
    """Ticks a frame may run ahead of the last one believed; 0: any."""


def ugv_limits(scenario: Scenario) -> MotionLimits:
    """The UGV's body: its speed limit, float32 slack, and the frames a clock may skip."""
    dt = scenario.map.dt
    gap = 1 if scenario.timing.mode == "lockstep" else round(REALTIME_GAP / dt)
    return MotionLimits(scenario.ugv.max_speed, TELEMETRY_ALLOWANCE, dt, max_gap=gap)


def obstacle_limits(scenario: Scenario) -> MotionLimits:
    """The obstacles: Eq. (3)'s V, the sensor's noise and the tracker's variance bound."""
    noise = DETECTION_SIGMAS * scenario.sensor.position_noise + TELEMETRY_ALLOWANCE
    return MotionLimits(scenario.obstacles.max_speed, noise, scenario.map.dt,
                        scenario.tracker.max_position_variance)


def _step(limits: MotionLimits, ticks: int, distance: float, extra: float = 0.0) -> Verdict:
    bound = limits.max_speed * ticks * limits.dt + limits.allowance + extra
    if not distance <= bound:  # NaN is not believed either
        return f"moved {distance:.2f} m in {ticks * limits.dt:.1f} s (bound {bound:.2f} m)"
    return None


def implausible_telemetry(limits: MotionLimits, last: tuple[int, VehicleState] | None,
                          tick: int, state: VehicleState) -> Verdict:
    """Why frame ``tick`` at ``state`` cannot follow ``last`` (tick, state), or None.

    Only frames after ``last`` are judged here; a frame at or before it is the shell's
    to handle (a repeat, or world_sim's restart)."""
    if last is None or tick <= last[0]:
        return None
    if limits.max_gap and tick - last[0] > limits.max_gap:
        return (f"telemetry tick {tick} jumped {(tick - last[0]) * limits.dt:.1f} s ahead of "
                f"tick {last[0]} (at most {limits.max_gap * limits.dt:.1f} s)")
    distance = math.hypot(state.x - last[1].x, state.y - last[1].y)
    why = _step(limits, tick - last[0], distance)
    return None if why is None else f"telemetry tick {tick}: {why}"


def _sigma(limits: MotionLimits, covariance: tuple[float, ...]) -> float:
    """Standard deviation (m) of the larger position variance, at most the tracker's."""
    if len(covariance) < 6:
        return 0.0
    variance = max(covariance[0], covariance[5])
    if not variance >= 0.0:  # negative or NaN: claim no uncertainty at all
        return 0.0
    return math.sqrt(min(variance, limits.max_variance))


def implausible_tracks(limits: MotionLimits, last: TrackList | None, tracks: TrackList,
                       clock: int | None) -> Verdict:
    """Why ``tracks`` cannot follow the last list believed, or None.

    ``clock`` is the newest frame of the run believed (world_sim's telemetry): a list
    from a later sensor frame is from the future. A list from the last believed sensor
    frame is believed only if it repeats that frame's tracks (an observer publishes a list
    every frame: between sensor frames, and while it is still blind, it repeats its last
    one); a different list for that frame is a second list, one from an earlier frame is
    out of order. Each track that was in the last list may move at most its bound."""
    tick = tracks.source_tick
    if clock is not None and tick > clock + 1:
        return f"track list of frame {tick} is ahead of the run's frame {clock}"
    if last is None:
        return None
    if tick == last.source_tick:
        return None if tracks.tracks == last.tracks else (
            f"a second, different track list for sensor frame {tick}")
    if tick < last.source_tick:
        return f"track list of frame {tick} after frame {last.source_tick}: out of order"
    before = {t.id: t for t in last.tracks}
    ticks = tick - last.source_tick
    reach = limits.max_speed * ticks * limits.dt + limits.allowance  # _step's bound, extra aside
    for track in tracks.tracks:
        old = before.get(track.id)
        if old is None:
            continue
        distance = math.hypot(track.x - old.x, track.y - old.y)
        if distance <= reach:  # within the bound whatever the spread (>= 0): the usual track
            continue
        spread = TRACK_SIGMAS * (_sigma(limits, old.covariance) + _sigma(limits, track.covariance))
        if distance <= reach + spread:
            continue  # without building a verdict
        why = _step(limits, ticks, distance, spread)
        if why is not None:
            return f"track {track.id} of frame {tick}: {why}"
    return None
