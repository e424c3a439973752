"""One fleet episode in one process: N planners, M observers and the fleet's world.

The loop is :mod:`compose.run.inprocess`'s, once per vehicle: truth of frame k -> each
drone's observer senses every body (the obstacles and the UGVs, unlabelled) -> each
UGV's planner reads the tracks of the drones that serve it, fused when several
(uav_observer.fusion, track to track) -> setpoints for frame k -> the world advances.
States and setpoints pass through the MAVLink wire's float32 rounding and each vehicle's
links (compose.run.episode_links) as in the one-vehicle run.

A robot's own body is among the drones' tracks: its planner drops the tracks whose centre
lies within touching distance of its own (``ugv.radius + obstacles.radius``), where no
other body can be without having hit it already. With ``fleet.robots_known`` the planner
also drops the tracks at the other robots and reads those robots' states instead, as
confirmed tracks with ids from :data:`ROBOT_ID_BASE` (their telemetry, shared).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from compose.run.episode_links import EpisodeLinks, failsafe_stop
from compose.run.inprocess import observe
from compose.run.survey_run import build_planner
from protocol.fleet import serving, ugv_ids, ugv_scenarios
from protocol.fleet_processes import ROBOT_ID_BASE, own_view
from protocol.mavlink import as_received, as_received_command
from protocol.messages import TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from uav_observer import make_observer
from uav_observer.fusion import TrackFusion
from uav_observer.kalman import Kinematics
from ugv_planner.global_path import NoGlobalPath
from world_sim.fleet_world import FleetDigest, FleetTruth, FleetWorld

__all__ = ["ROBOT_ID_BASE", "FleetResult", "VehicleResult", "check_planners", "fleet_columns",
           "fleet_row",
           "format_fleet", "own_view", "run_fleet_episode"]



@dataclass(frozen=True, slots=True)
class VehicleResult:
    """One UGV's episode."""

    id: str
    outcome: str
    """``success``, ``collision``, ``timeout`` or ``no_global_path``."""
    time: float
    """When its episode ended (s): its time to goal on success."""
    path_length: float
    min_separation: float
    """Smallest gap (m) to an obstacle or another robot."""
    collided_with: str = ""
    """``obstacle``, ``terrain`` or ``robot`` after a collision."""


@dataclass(frozen=True, slots=True)
class FleetResult:
    """The fleet's outcome and each vehicle's."""

    outcome: str
    """``success`` when every UGV reached its goal, else ``collision`` if any collided,
    else ``timeout``."""
    time: float
    ticks: int
    vehicles: tuple[VehicleResult, ...]
    planner_time: float
    """Mean wall time of one planner's ``plan`` call (s)."""
    observer_time: float
    digest: str
    """SHA-256 of every frame's robot states and setpoints (full ``repr`` precision)."""
    events: tuple[tuple[str, str, float], ...] = field(default_factory=tuple)
    """(UGV id, event kind, t) of every event, in order."""
    truths: tuple[FleetTruth, ...] = ()
    """Every frame's truth, when recorded."""
    trajectory: str = ""
    """The fleet's trajectory digest (world_sim.fleet_world.FleetDigest): what world_sim's
    fleet process logs for the same episode in lockstep."""

    @property
    def reached(self) -> int:
        return sum(v.outcome == "success" for v in self.vehicles)

    @property
    def makespan(self) -> float:
        """When the last UGV reached its goal (s); nan unless all did."""
        return max(v.time for v in self.vehicles) if self.outcome == "success" else math.nan

    @property
    def first_collision(self) -> float:
        """When the first UGV collided (s); nan if none did."""
        hits = [v.time for v in self.vehicles if v.outcome == "collision"]
        return min(hits) if hits else math.nan

    def collisions(self, what: str) -> int:
        """How many UGVs ended hitting ``what`` (``obstacle``, ``terrain``, ``robot``)."""
        return sum(v.collided_with == what for v in self.vehicles)


def run_fleet_episode(scenario: Scenario, record: bool = False) -> FleetResult:
    """Run a fleet scenario until every UGV reached its goal, collided or timed out;
    ``record`` keeps every frame's truth (for a drawing)."""
    world = FleetWorld(scenario)
    ids = ugv_ids(scenario)
    try:
        planners = [_named(i, build_planner, v, _true_map(world, v))
                    for i, v in enumerate(world.vehicles)]
    except NoGlobalPath:
        lost = tuple(VehicleResult(i, "no_global_path", 0.0, 0.0, math.inf) for i in ids)
        return FleetResult("no_global_path", 0.0, 0, lost, 0.0, 0.0, "")
    return _Loop(scenario, world, planners).run(record)


def _named(i: int, build: Any, *args: Any) -> Any:
    """``build(*args)`` with a bad setting of UGV ``i`` named ``ugvs[i]: ...``."""
    from protocol.errors import ScenarioError

    try:
        return build(*args)
    except ScenarioError as exc:
        raise ScenarioError(f"ugvs[{i}]: {exc}") from None


def check_planners(scenario: Scenario) -> None:
    """Build every UGV's planner once, so a bad name or param fails before a run starts."""
    from ugv_planner.registry import make_planner

    for i, vehicle in enumerate(ugv_scenarios(scenario)):
        _named(i, make_planner, vehicle, True)


def _true_map(world: FleetWorld, vehicle: Scenario) -> Any:
    from protocol.terrain import terrain_items, terrain_map

    m = vehicle.map
    items = terrain_items(vehicle.terrain, vehicle.seed, m.width, m.height)
    return terrain_map(items, m.width, m.height)


class _Loop:
    """The per-frame wiring of one fleet episode."""

    def __init__(self, scenario: Scenario, world: FleetWorld, planners: list[Any]) -> None:
        self.scenario, self.world, self.planners = scenario, world, planners
        self.observers = [make_observer(d) for d in world.drones]
        self.drone_links = [EpisodeLinks(d) for d in world.drones]
        self.ugv_links = [EpisodeLinks(v) for v in world.vehicles]
        self.serving = serving(scenario)
        o = scenario.obstacles
        self.fusion = TrackFusion(Kinematics("cv", o.max_acceleration,
                                             scenario.tracker.process_noise),
                                  scenario.tracker.gate_probability)
        self.touch = tuple(v.ugv.radius + o.radius for v in world.vehicles)
        self.radii = (tuple(v.ugv.radius for v in world.vehicles)
                      if scenario.fleet.robots_known else None)
        self.hash = hashlib.sha256()
        self.plan_s = self.observe_s = 0.0
        self.plans = self.frames = 0

    def run(self, record: bool) -> FleetResult:
        world, ids = self.world, ugv_ids(self.scenario)
        events: list[tuple[str, str, float]] = []
        truths = [world.truth]
        trajectory = FleetDigest()
        trajectory.frame(world.truth)
        while not world.done:
            commands = self.frame()
            truth, happened = world.step(commands)
            trajectory.frame(truth)
            trajectory.events(happened)
            events += [(ids[i], str(e.kind), e.t) for i, e in happened]
            if record:
                truths.append(truth)
        truth = world.truth
        vehicles = tuple(VehicleResult(ids[i], str(o), world.end_time[i],
                                       world.path_length[i], world.min_separation[i],
                                       world.collided_with[i])
                         for i, o in enumerate(world.outcomes))
        outcomes = {v.outcome for v in vehicles}
        outcome = ("success" if outcomes == {"success"} else
                   "collision" if "collision" in outcomes else "timeout")
        return FleetResult(outcome, truth.t, truth.tick, vehicles,
                           self.plan_s / max(self.plans, 1),
                           self.observe_s / max(self.frames, 1), self.hash.hexdigest(),
                           tuple(events), tuple(truths) if record else (),
                           trajectory.hexdigest())

    def frame(self) -> list[VelocityCommand | None]:
        """Observe with every drone, then plan for every running UGV."""
        truth, world = self.world.truth, self.world
        t0 = time.perf_counter()
        bodies = world.bodies()
        lists = []
        for j, obs in enumerate(self.observers):
            uav = as_received(truth.uavs[j])
            sensed = self.drone_links[j].observe(bodies, uav, truth.t)
            lists.append(observe(obs, sensed, truth.tick, truth.t))
        t1 = time.perf_counter()
        self.observe_s += t1 - t0
        self.frames += 1
        states = [as_received(u) for u in truth.ugvs]
        commands: list[VelocityCommand | None] = []
        for i, planner in enumerate(self.planners):
            if world.outcomes[i] is not None:
                commands.append(None)
                continue
            t2 = time.perf_counter()
            command = self.plan(i, planner, lists, states, truth.tick, truth.t)
            self.plan_s += time.perf_counter() - t2
            self.plans += 1
            self.hash.update(repr((i, truth.ugvs[i], command.vx, command.vy)).encode())
            commands.append(self.ugv_links[i].deliver_command(as_received_command(command)))
        return commands

    def plan(self, i: int, planner: Any, lists: Sequence[TrackList],
             states: Sequence[VehicleState], tick: int, t: float) -> VelocityCommand:
        drones = [lists[j] for j in self.serving[i]]
        tracks = drones[0]
        for other in drones[1:]:
            tracks = self.fusion.fuse(other, tracks, tick, t)
        got, state, _reason = self.ugv_links[i].plan_inputs(tracks, states[i], t)
        if got is None or state is None:
            return failsafe_stop(tick, t)[0]
        states = [state if k == i else s for k, s in enumerate(states)]
        view = own_view(got, i, states, self.touch, self.radii)
        command: VelocityCommand = planner.plan(view, state, tick, t)[0]
        return command


def fleet_columns(scenario: Scenario) -> list[str]:
    """Sweep columns of a fleet beside ``outcome``: fleet figures, then each UGV's."""
    per = [f"{i}_{c}" for i in ugv_ids(scenario) for c in ("outcome", "time", "hit")]
    return ["success", "reached", "makespan", "first_collision", "robot_collisions",
            "obstacle_collisions", "terrain_collisions", *per]


def fleet_row(scenario: Scenario) -> dict[str, Any]:
    """One sweep row of a fleet episode: ``success`` is 1 when every UGV reached its goal."""
    r = run_fleet_episode(scenario)
    row: dict[str, Any] = {
        "outcome": r.outcome, "time": round(r.time, 6), "ticks": r.ticks,
        "path_length": round(sum(v.path_length for v in r.vehicles), 6),
        "min_separation": round(min(v.min_separation for v in r.vehicles), 6),
        "planner_time_us": round(r.planner_time * 1e6, 2),
        "observer_time_us": round(r.observer_time * 1e6, 2),
        "success": int(r.outcome == "success"), "reached": r.reached,
        "makespan": "" if math.isnan(r.makespan) else round(r.makespan, 6),
        "first_collision": "" if math.isnan(r.first_collision) else round(r.first_collision, 6),
        "robot_collisions": r.collisions("robot"),
        "obstacle_collisions": r.collisions("obstacle"),
        "terrain_collisions": r.collisions("terrain")}
    for v in r.vehicles:
        row[f"{v.id}_outcome"] = v.outcome
        row[f"{v.id}_time"] = round(v.time, 6) if math.isfinite(v.time) else ""
        row[f"{v.id}_hit"] = v.collided_with
    return row


def format_fleet(r: FleetResult) -> str:
    """The fleet's outcome line, then one line per UGV."""
    head = (f"outcome={r.outcome} reached={r.reached}/{len(r.vehicles)} time={r.time:.1f}s "
            f"ticks={r.ticks} robot_collisions={r.collisions('robot')} "
            f"obstacle_collisions={r.collisions('obstacle')} "
            f"terrain_collisions={r.collisions('terrain')}")
    lines = [f"  {v.id}: outcome={v.outcome} time={v.time:.1f}s path_length="
             f"{v.path_length:.2f}m min_separation={v.min_separation:.3f}m"
             + (f" hit={v.collided_with}" if v.collided_with else "") for v in r.vehicles]
    return "\n".join([head, *lines])
