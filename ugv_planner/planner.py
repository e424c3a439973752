"""The planners behind one interface: the paper's (Sec. II-A) and a straight-line baseline.

``PaperPlanner.plan`` is a thin object around the pure step :func:`paper_step`, which
takes a frozen :class:`PaperState` and returns a new one: same inputs in the same order
give the same outputs, bit for bit. Tracks whose status is not CONFIRMED are ignored; the
planner does not care whether ideal perception or the tracker produced them.

The decision is made afresh every frame, as in the paper: case 6 aims around "the
dynamic obstacle's current position" (docs/paper.md). ``planner.params.hold_targets = true``
(not the paper's, off by default) instead holds a detour point of case 3, 4 or 6 until it
is reached (``planner.params.target_tolerance``) or the situation changes: another most critical
obstacle, the path clears (case 1), the obstacle no longer blocks (case 5), it turns into a
case 2 obstacle, or the waypoint changes.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

from protocol.maps import DensityEstimate
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap
from ugv_planner.cases import Case, Reaction, classify, head_for, react
from ugv_planner.critical import make_path, most_critical_obstacle
from ugv_planner.critical_radius import choose_radius, paper_table
from ugv_planner.geometry import Vec
from ugv_planner.memory import Observation, update_memory
from ugv_planner.paper_params import AUTO_FALLBACK, PaperParams
from ugv_planner.terrain_view import TerrainPoints, TerrainView, steer_clear
from ugv_planner.waypoints import advance_waypoint, at_goal

__all__ = [
    "Capability",
    "Decision",
    "HeldTarget",
    "PaperPlanner",
    "PaperState",
    "Planner",
    "StraightPlanner",
    "paper_step",
]

_DETOUR_CASES = (Case.CASE_3, Case.CASE_4, Case.CASE_6)


class Capability(enum.Enum):
    """What a plug-in declares about itself in ``capabilities``, for the tools around it."""

    PRIVILEGED = "privileged"
    """It sees more than the tracks (the world's future): built only in-process (the
    in-process runner, sweeps), refused by the ``ugv-planner`` process."""
    SOLVABLE = "solvable"
    """After its first frame it says, as ``solvable: bool``, whether a collision-free path
    existed: sweeps add the ``solvable`` column and comparisons the success among those."""
    TERRAIN = "terrain"
    """It takes the static terrain map through ``see_terrain(map)`` before its first frame
    (the true map, or the drone's); a plug-in without it plans as in an empty world."""


class Planner(Protocol):
    """What every UGV planner core offers: one decision per frame, no I/O.

    The contract of a plug-in (docs/planners.md): it sees the confirmed and tentative
    tracks of frame ``tick`` and its own vehicle state as telemetry reported it, never
    the truth; it keeps its own state between calls; it returns the velocity setpoint for
    the frame and the plan record recorders see. Same inputs in the same order give the
    same outputs (no clock, no unseeded randomness, no I/O).

    A plug-in may declare ``capabilities`` (a ``frozenset`` of :class:`Capability`); the
    registry reads the declaration, none if it has none.
    """

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """The velocity setpoint and the decision record for frame ``tick`` at time ``t``."""
        ...


@dataclass(frozen=True, slots=True)
class HeldTarget:
    """An intermediate target being held, with what it was chosen for."""

    obstacle_id: int
    point: Vec
    waypoint_index: int


@dataclass(frozen=True, slots=True)
class PaperState:
    """Everything the paper's planner remembers between frames."""

    memory: Mapping[int, tuple[Observation, ...]] = field(default_factory=dict)
    waypoint_index: int = 0
    held: HeldTarget | None = None


@dataclass(frozen=True, slots=True)
class Decision:
    """One frame's decision, before it becomes a command and a :class:`PlanState`."""

    case: int
    velocity: Vec
    waypoint_index: int
    most_critical_obstacle: int = -1
    intermediate_target: Vec | None = None

    def outputs(self, tick: int, t: float, critical_radius: float = 0.0,
                density: float = -1.0) -> tuple[VelocityCommand, PlanState]:
        """The command and the plan record (``stamp_ns = 0``: the shell stamps it), with
        the r_ca used and the density it was chosen for (PlanState's fields)."""
        vx, vy = self.velocity
        target = () if self.intermediate_target is None else self.intermediate_target
        return (VelocityCommand(tick, t, vx, vy),
                PlanState(tick=tick, t=t, case=self.case,
                          most_critical_obstacle=self.most_critical_obstacle,
                          intermediate_target=target, waypoint_index=self.waypoint_index,
                          vx=vx, vy=vy, critical_radius=critical_radius, density=density))


def _still_held(held: HeldTarget | None, obstacle_id: int, case: Case, waypoint_index: int,
                robot: Vec, tolerance: float) -> HeldTarget | None:
    if held is None or case not in _DETOUR_CASES:
        return None
    if held.obstacle_id != obstacle_id or held.waypoint_index != waypoint_index:
        return None
    dx, dy = held.point[0] - robot[0], held.point[1] - robot[1]
    return None if dx * dx + dy * dy <= tolerance * tolerance else held


def observed_at(tracks: TrackList) -> float:
    """When the track positions were true (s): their sensor frame's ``source_t``.

    A slow sensor republishes its last list and a late one delivers old positions, so
    ``TrackList.t`` (the publication frame) would stamp stale positions as new and give
    the cubic extrapolation a staircase.
    """
    return tracks.source_t


def predicted_to(tracks: TrackList, t: float, observed: float) -> TrackList:
    """Tracks moved at their own velocity from ``observed`` to ``t`` (latency compensation).

    x(t) = x + vx (t - observed): the constant-velocity prediction a tracker would make.
    """
    age = t - observed
    if age <= 0.0:
        return tracks
    moved = tuple(dataclasses.replace(k, x=k.x + k.vx * age, y=k.y + k.vy * age)
                  for k in tracks.tracks)
    return dataclasses.replace(tracks, tracks=moved)


def paper_step(state: PaperState, tracks: TrackList, ugv: VehicleState, t: float,
               waypoints: Sequence[Vec], goal_tolerance: float, speed: float,
               params: PaperParams) -> tuple[PaperState, Decision]:
    """One frame of the paper's algorithm (Sec. II-A, Fig. 3) as a pure function."""
    robot = (ugv.x, ugv.y)
    index = advance_waypoint(state.waypoint_index, robot, waypoints, goal_tolerance)
    observed = observed_at(tracks)
    if params.latency_compensation and params.track_input == "state":
        tracks, observed = predicted_to(tracks, t, observed), t
    memory = update_memory(state.memory, tracks.tracks, robot, observed,
                           params.radius, params.track_input == "measured")
    if at_goal(index, robot, waypoints, goal_tolerance):
        return PaperState(memory, index), Decision(Case.CASE_1, (0.0, 0.0), index)
    path = make_path(robot, waypoints[index], speed)
    found = most_critical_obstacle(memory, path, params)
    if found is None:
        reaction = react(Case.CASE_1, None, path, params)
        return PaperState(memory, index), _decision(Case.CASE_1, reaction, index, -1, speed)
    obstacle_id, history = found
    case = classify(history, path, params, t)
    held = (_still_held(state.held, obstacle_id, case, index, robot, params.target_tolerance)
            if params.hold_targets else None)
    if held is not None:
        reaction = head_for(path, held.point)
    else:
        reaction = react(case, history, path, params)
        if params.hold_targets and reaction.intermediate_target is not None:
            held = HeldTarget(obstacle_id, reaction.intermediate_target, index)
    decision = _decision(case, reaction, index, obstacle_id, speed)
    return PaperState(memory, index, held), decision


def _decision(case: Case, reaction: Reaction, index: int, obstacle_id: int,
              speed: float) -> Decision:
    hx, hy = reaction.heading
    velocity = (speed * hx, speed * hy)
    return Decision(int(case), velocity, index, obstacle_id, reaction.intermediate_target)


class PaperPlanner:
    """The paper's local planner (Sec. II-A) over the global path ``waypoints`` at ``speed``."""

    Params = PaperParams
    capabilities: ClassVar[frozenset[Capability]] = frozenset({Capability.TERRAIN})

    def __init__(self, params: PaperParams, waypoints: Sequence[Vec], goal_tolerance: float,
                 speed: float = 2.0, robot_radius: float = 0.25) -> None:
        self._auto = params.auto
        self._params = (dataclasses.replace(params, critical_radius=AUTO_FALLBACK)
                        if params.auto else params)
        self._density = -1.0
        self._speed = speed
        self._waypoints = tuple(waypoints)
        self._goal_tolerance = goal_tolerance
        self._state = PaperState()
        self._terrain: TerrainPoints | None = None
        self._robot_radius = robot_radius
        self._guard: TerrainView | None = None

    def see_density(self, estimate: DensityEstimate) -> None:
        """With ``critical_radius = "auto"``, r_ca for the drone's new density estimate
        (ugv_planner.critical_radius.choose_radius on the shipped Fig. 5 table)."""
        if not self._auto or estimate.value < 0.0:
            return
        choice = choose_radius(paper_table(), estimate.value, AUTO_FALLBACK)
        self._params = dataclasses.replace(self._params, critical_radius=choice.radius)
        self._density = estimate.value

    @property
    def critical_radius(self) -> float:
        """The r_ca in force (m)."""
        return self._params.radius

    def see_terrain(self, terrain: TerrainMap) -> None:
        """Treat the map's boundary points in the critical area as static obstacles, and
        turn a heading into terrain clear of it (terrain_view.steer_clear)."""
        self._terrain = TerrainPoints(terrain, 0.25) if terrain.items else None
        self._guard = (TerrainView(terrain, self._robot_radius + 0.02) if terrain.items
                       else None)

    def follow(self, waypoints: Sequence[Vec]) -> None:
        """A new global path (a replan): its first waypoint is next; the obstacle memory
        (the stored positions the cases are judged on) is kept, a held target dropped."""
        self._waypoints = tuple(waypoints)
        self._state = dataclasses.replace(self._state, waypoint_index=0, held=None)

    @classmethod
    def from_scenario(cls, scenario: Scenario, params: PaperParams) -> PaperPlanner:
        """The plug-in constructor: ``[planner.params]`` and ``planner.speed``."""
        return cls(params, scenario.waypoints, scenario.ugv.goal_tolerance,
                   scenario.planner.speed, scenario.ugv.radius)

    @property
    def state(self) -> PaperState:
        """The state after the last frame."""
        return self._state

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """One frame: see :func:`paper_step`."""
        if self._terrain is not None:
            tracks = self._terrain.tracks(tracks, (ugv.x, ugv.y), self._params.radius)
        self._state, decision = paper_step(self._state, tracks, ugv, t, self._waypoints,
                                           self._goal_tolerance, self._speed, self._params)
        if self._guard is not None:
            velocity = steer_clear(self._guard, (ugv.x, ugv.y), decision.velocity)
            decision = dataclasses.replace(decision, velocity=velocity)
        return decision.outputs(tick, t, self.critical_radius, self._density)


class StraightPlanner:
    """The lower baseline: no avoidance, straight at the current waypoint at ``speed``."""

    capabilities: ClassVar[frozenset[Capability]] = frozenset()

    def __init__(self, speed: float, waypoints: Sequence[Vec], goal_tolerance: float) -> None:
        self._speed = speed
        self._waypoints = tuple(waypoints)
        self._goal_tolerance = goal_tolerance
        self._index = 0

    @classmethod
    def from_scenario(cls, scenario: Scenario, params: None = None) -> StraightPlanner:
        """The plug-in constructor (no settings beyond ``planner.speed``)."""
        return cls(scenario.planner.speed, scenario.waypoints, scenario.ugv.goal_tolerance)

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """Head for the current waypoint; case 0 (no cases); zero velocity at the goal."""
        robot = (ugv.x, ugv.y)
        self._index = advance_waypoint(self._index, robot, self._waypoints,
                                       self._goal_tolerance)
        velocity = (0.0, 0.0)
        if not at_goal(self._index, robot, self._waypoints, self._goal_tolerance):
            path = make_path(robot, self._waypoints[self._index], self._speed)
            velocity = path.intended_velocity
        return Decision(0, velocity, self._index).outputs(tick, t)
