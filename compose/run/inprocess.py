"""One episode with the three cores wired together in one process, no network.

The loop is exactly the multi-process lockstep loop: truth of frame k -> observer ->
tracks -> planner -> setpoint for frame k -> world advances to k + 1. Vehicle state and
setpoints pass through :func:`protocol.mavlink.as_received` / ``as_received_command``
(the float32 rounding of the MAVLink wire), so a lockstep run with the same seed gives
the same trajectory bit for bit. The scenario's links (:mod:`compose.run.episode_links`) are
applied where each message is consumed, as the processes apply them in lockstep.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from compose.run.episode_links import EpisodeLinks, failsafe_stop
from compose.run.survey_run import build_planner, mapping_metrics, survey_frame
from protocol.maps import DensityEstimate, OccupancyMap, mapping_on
from protocol.mavlink import as_received, as_received_command
from protocol.messages import (
    ObstacleTruth,
    PlanState,
    TrackList,
    VehicleState,
    VelocityCommand,
    WorldEvent,
    WorldTruth,
)
from protocol.scenario import PlannerConfig, Scenario
from uav_observer import TrackingMetrics, make_observer, make_sensor
from uav_observer.observer import IdealObserver, TrackerObserver
from uav_observer.onboard import UgvPerception
from uav_observer.survey import Surveyor
from ugv_planner.failsafe import held_while_blind
from ugv_planner.global_path import NoGlobalPath, planned_scenario
from ugv_planner.planner import Capability
from ugv_planner.registry import capabilities_of
from world_sim import World

__all__ = ["EpisodeResult", "Recording", "no_global_path", "run_episode"]


@dataclass(slots=True)
class Recording:
    """Everything an episode produced, frame by frame (for plots and equivalence tests)."""

    truths: list[WorldTruth] = field(default_factory=list)
    tracks: list[TrackList] = field(default_factory=list)
    plans: list[PlanState] = field(default_factory=list)
    events: list[WorldEvent] = field(default_factory=list)
    maps: list[OccupancyMap] = field(default_factory=list)
    """The drone's maps as published on ``uav/map`` (survey mode)."""
    densities: list[DensityEstimate] = field(default_factory=list)
    """The drone's density estimates as published on ``uav/density`` (survey mode)."""


@dataclass(frozen=True, slots=True)
class EpisodeResult:
    """Outcome and figures of merit of one episode."""

    outcome: str
    """``success``, ``collision``, ``timeout`` or ``no_global_path`` (at once on the true
    map; on the drone's map once the map has shown it, ``time`` then)."""
    time: float
    """Simulation time at the end (s)."""
    ticks: int
    path_length: float
    """Distance the UGV drove (m)."""
    min_separation: float
    """Smallest body-to-body gap over the episode (m); negative means overlap."""
    planner_time: float
    """Mean wall time of one ``plan`` call (s)."""
    observer_time: float
    """Mean wall time of one observer ``update`` call (s)."""
    recording: Recording | None = None
    tracking: dict[str, float] = field(default_factory=dict)
    """Tracking metrics (RMSE, GOSPA, ...) when the tracker is in the loop."""
    solvable: bool | None = None
    """What a planner that searches with the world's future (the oracle) found: whether a
    collision-free path existed for this robot model; None for every other planner."""
    links: dict[str, int] = field(default_factory=dict)
    """``links_*`` counts (lost, late, reordered per link) when a link has a stage."""
    terrain_id: str = ""
    """The static item the UGV hit (``terrain.discs[0]``, ...); empty if it hit none."""
    mapping: dict[str, float] = field(default_factory=dict)
    """Survey mode: the drone's final map against the truth (``map_coverage``,
    ``map_agreement``), its last density estimate against the true density
    (``density``, ``density_error``, ``true_density``) and the global path's
    ``replans`` on the drone's map, the ``critical_radius`` last used by a planner that
    has one (compose.run.survey_run.mapping_metrics)."""


def run_episode(scenario: Scenario, record: bool = False) -> EpisodeResult:
    """Run ``scenario`` to success, collision or timeout."""
    world = World(scenario)
    observer = make_observer(scenario)
    try:
        planner = build_planner(scenario, world.terrain_map)
        return _run(scenario, world, observer, planner, record)
    except NoGlobalPath:  # at once on the true map, or once the drone's map has come
        return EpisodeResult("no_global_path", world.truth.t, world.truth.tick,
                             world.path_length, world.min_separation, 0.0, 0.0,
                             Recording([world.truth]) if record else None)


def _run(scenario: Scenario, world: World, observer: IdealObserver | TrackerObserver,
         planner: Any, record: bool) -> EpisodeResult:
    survey = (Surveyor(scenario, world.terrain_map)
              if mapping_on(scenario.uav.mode, scenario.mapping.enabled) else None)
    rec = Recording() if record else None
    metrics = TrackingMetrics() if scenario.sensor.perception == "tracker" else None
    sensor = make_sensor(scenario.sensor)
    links = EpisodeLinks(scenario)
    # perception on the robot (onboard.platforms), fed the drone's list as it arrived
    ugv_side = (UgvPerception(scenario, world.terrain_map, links.tracks)
                if scenario.onboard.platforms != "drone" else None)
    truth = world.truth
    plan_s = observe_s = 0.0
    frames = 0
    hit = ""
    while not world.done:
        t0 = time.perf_counter()
        uav = as_received(truth.uav)
        sensed = links.observe(truth.obstacles, uav, truth.t)
        tracks = observe(observer, sensed, truth.tick, truth.t)
        if survey is not None:
            survey_frame(survey, planner, sensed, tracks, truth, rec)
        t1 = time.perf_counter()
        command, plan = _plan_over_links(planner, links, tracks, truth, ugv_side,
                                         scenario.planner)
        t2 = time.perf_counter()
        observe_s += t1 - t0
        plan_s += t2 - t1
        frames += 1
        if metrics is not None:
            metrics.add_in_view(truth.obstacles, tracks.tracks, sensor.footprint(uav))
        if rec is not None:
            rec.truths.append(truth)
            rec.tracks.append(tracks)
            rec.plans.append(plan)
        sent = as_received_command(command)
        truth, events = world.step(links.deliver_command(sent))
        hit = hit or next((e.terrain_id for e in events if e.terrain_id), "")
        if rec is not None:
            rec.events.extend(events)
    if rec is not None:
        rec.truths.append(truth)
    assert world.outcome is not None  # done implies an outcome
    return EpisodeResult(
        outcome=str(world.outcome), time=truth.t, ticks=truth.tick,
        path_length=world.path_length, min_separation=world.min_separation,
        planner_time=plan_s / max(frames, 1), observer_time=observe_s / max(frames, 1),
        recording=rec, tracking=metrics.summary() if metrics is not None else {},
        solvable=_solvable(planner),
        links=links.counts(), terrain_id=hit,
        mapping=mapping_metrics(scenario, survey, planner) if survey is not None else {})


def _solvable(planner: Any) -> bool | None:
    """What a planner declaring ``Capability.SOLVABLE`` found; None for every other."""
    if Capability.SOLVABLE not in capabilities_of(type(planner)):
        return None
    found: bool | None = planner.solvable
    return found


def observe(observer: IdealObserver | TrackerObserver,
            sensed: tuple[tuple[ObstacleTruth, ...], VehicleState] | None, tick: int,
            t: float) -> TrackList:
    """One observer frame over ``links.uav_pose`` (protocol.links.PoseLink.observe): the
    obstacles as placed with the pose it holds; before any pose has arrived it cannot
    place a sensor frame and senses nothing (the tracker predicts, ideal perception has
    no tracks)."""
    if sensed is None:
        if isinstance(observer, TrackerObserver):
            return observer.update_external((), tick, t)
        return observer.update((), VehicleState(0, 0, 0, 0, 0, 0, 0), tick, t)
    return observer.update(sensed[0], sensed[1], tick, t)


def _plan_over_links(planner: Any, links: EpisodeLinks, tracks: TrackList,
                     truth: WorldTruth, ugv_side: UgvPerception | None,
                     planner_config: PlannerConfig) -> tuple[VelocityCommand, PlanState]:
    """Plan on what crossed the links by now, or stop as the planner's failsafe does (and
    as it holds while blind, ``planner.wait_while_blind``); with ``ugv_side`` the planner
    reads its list, the drone's list fused on the robot."""
    ugv = as_received(truth.ugv)
    if ugv_side is not None:  # the drone's list crosses links.tracks into the robot's side
        tracks = ugv_side.update(tracks, truth.obstacles, ugv, truth.tick, truth.t)
    got_tracks, state, _reason = links.plan_inputs(tracks, ugv, truth.t)
    if got_tracks is None or state is None or held_while_blind(planner_config, got_tracks):
        return failsafe_stop(truth.tick, truth.t)
    result: tuple[VelocityCommand, PlanState] = planner.plan(got_tracks, state, truth.tick,
                                                             truth.t)
    return result


def no_global_path(scenario: Scenario) -> str | None:
    """The one line why ``global_path.enabled`` finds no path on the true map, else None:
    checked before processes start, so that none waits for a path that cannot come."""
    if not scenario.global_path.enabled:
        return None
    try:
        planned_scenario(scenario, World(scenario).terrain_map)
    except NoGlobalPath as exc:
        return str(exc)
    return None
