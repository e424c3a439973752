"""A policy (observation -> action) as a planner plug-in, and the observation it sees.

A policy trained in the Gymnasium environment (:mod:`compose.study.gym_env`) runs unchanged in
``cosim run``, ``cosim sweep`` and the ``ugv-planner`` process as
``planner.name = "compose.study.policy:PolicyPlanner"`` with ``planner.params.policy =
"package.module:callable"``. Both sides build the observation with
:class:`ObservationSpec` from the same tracks and UGV state, and turn the action into
the setpoint with :func:`setpoint_of`, so the environment's episode and the planner's
are the same trajectory. Only numpy here: the planner process needs no Gymnasium.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from protocol.messages import PlanState, TrackList, TrackStatus, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from ugv_planner.planner import Capability
from ugv_planner.waypoints import advance_waypoint, at_goal

__all__ = ["ObservationSpec", "PolicyPlanner", "head_for_goal", "setpoint_of", "sidestep"]

Observation = dict[str, np.ndarray]
Policy = Callable[[Observation], Any]


@dataclass(frozen=True, slots=True)
class ObservationSpec:
    """Shape and bounds of the observation (compose/study/gym_env.py documents the fields)."""

    max_tracks: int
    position_bound: float
    """|position| bound (m), absolute or relative: twice the map's larger side."""
    speed_bound: float
    """|velocity| bound (m/s): ten times the fastest body (a noisy track may exceed V)."""

    @classmethod
    def of(cls, scenario: Scenario, max_tracks: int = 16) -> ObservationSpec:
        """The spec for ``scenario``'s map and speeds."""
        side = max(scenario.map.width, scenario.map.height)
        fastest = max(scenario.ugv.max_speed, scenario.obstacles.max_speed)
        return cls(max_tracks, 2.0 * side, 10.0 * fastest)

    def bounds(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """(low, high) float32 arrays of ``ugv``, ``goal`` and ``tracks``."""
        p, v = self.position_bound, self.speed_bound
        ugv = np.array([p, p, v, v], dtype=np.float32)
        row_high = np.array([p, p, v, v, p], dtype=np.float32)
        row_low = np.array([-p, -p, -v, -v, 0.0], dtype=np.float32)
        goal = np.full(2, p, dtype=np.float32)
        return {"ugv": (-ugv, ugv), "goal": (-goal, goal),
                "tracks": (np.tile(row_low, (self.max_tracks, 1)),
                           np.tile(row_high, (self.max_tracks, 1)))}

    def observe(self, tracks: TrackList, ugv: VehicleState,
                waypoint: tuple[float, float]) -> Observation:
        """The observation from what a planner receives (values past the bounds clipped)."""
        rows = sorted(((k.x - ugv.x, k.y - ugv.y, k.vx, k.vy, k.radius) for k in tracks.tracks
                       if k.status == TrackStatus.CONFIRMED),
                      key=lambda r: math.hypot(r[0], r[1]))
        table = np.zeros((self.max_tracks, 5), dtype=np.float32)
        mask = np.zeros(self.max_tracks, dtype=np.int8)
        if rows:
            kept = np.asarray(rows[: self.max_tracks], dtype=np.float32)
            table[: len(kept)] = kept
            mask[: len(kept)] = 1
        parts = {"ugv": np.array([ugv.x, ugv.y, ugv.vx, ugv.vy], dtype=np.float32),
                 "goal": np.array([waypoint[0] - ugv.x, waypoint[1] - ugv.y], dtype=np.float32),
                 "tracks": table}
        bounds = self.bounds()
        out = {key: np.clip(value, *bounds[key]) for key, value in parts.items()}
        out["mask"] = mask
        return out


def setpoint_of(action: Any, max_speed: float, tick: int, t: float) -> VelocityCommand:
    """The velocity setpoint of a normalised action: v = V a (m/s)."""
    ax, ay = (float(a) for a in np.asarray(action, dtype=np.float64).reshape(2))
    return VelocityCommand(tick, t, max_speed * ax, max_speed * ay)


def head_for_goal(obs: Mapping[str, np.ndarray]) -> np.ndarray:
    """A scripted policy: full speed at the current waypoint (``straight`` as a policy)."""
    goal = obs["goal"].astype(np.float64)
    norm = float(np.hypot(*goal))
    return (goal / norm if norm > 0.0 else goal).astype(np.float32)


def sidestep(obs: Mapping[str, np.ndarray]) -> np.ndarray:
    """A scripted policy: at the waypoint, turning 60 degrees away from the nearest track
    while it is within 1.5 m (an example of the loop, not a good planner)."""
    heading = head_for_goal(obs).astype(np.float64)
    if obs["mask"][0]:
        dx, dy = float(obs["tracks"][0, 0]), float(obs["tracks"][0, 1])
        if math.hypot(dx, dy) < 1.5:
            side = -1.0 if heading[0] * dy - heading[1] * dx > 0.0 else 1.0
            c, s = math.cos(side * math.pi / 3), math.sin(side * math.pi / 3)
            heading = np.array([c * heading[0] - s * heading[1],
                                s * heading[0] + c * heading[1]])
    return heading.astype(np.float32)


def load_policy(path: str) -> Policy:
    """``package.module:callable`` -> the callable."""
    module, sep, name = path.partition(":")
    if not sep or not module or not name:
        raise ValueError(f"policy: {path!r} is not package.module:callable")
    try:
        found = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"policy: cannot load {path!r} ({exc})") from None
    if not callable(found):
        raise ValueError(f"policy: {path!r} is not callable")
    return found  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True)
class PolicyParams:
    """``[planner.params]`` of :class:`PolicyPlanner`."""

    policy: str = "compose.study.policy:head_for_goal"
    """The policy, ``package.module:callable`` taking the observation dict."""
    max_tracks: int = 16
    """Rows of the observation's track table (as the environment's ``max_tracks``)."""

    def __post_init__(self) -> None:
        if self.max_tracks < 1:
            raise ValueError(f"max_tracks: must be >= 1, got {self.max_tracks}")
        load_policy(self.policy)  # a bad path fails when the planner is built


class PolicyPlanner:
    """A policy of the Gymnasium environment as a planner plug-in (the Planner protocol)."""

    Params = PolicyParams
    capabilities: ClassVar[frozenset[Capability]] = frozenset()

    def __init__(self, scenario: Scenario, params: PolicyParams) -> None:
        self._policy = load_policy(params.policy)
        self._spec = ObservationSpec.of(scenario, params.max_tracks)
        self._waypoints = scenario.waypoints
        self._tolerance = scenario.ugv.goal_tolerance
        self._speed = scenario.ugv.max_speed
        self._index = 0

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """The policy's action on this frame's observation, as the setpoint."""
        robot = (ugv.x, ugv.y)
        self._index = advance_waypoint(self._index, robot, self._waypoints, self._tolerance)
        if at_goal(self._index, robot, self._waypoints, self._tolerance):
            command = VelocityCommand(tick, t, 0.0, 0.0)
        else:
            obs = self._spec.observe(tracks, ugv, self._waypoints[self._index])
            command = setpoint_of(self._policy(obs), self._speed, tick, t)
        return command, PlanState(tick=tick, t=t, case=0, waypoint_index=self._index,
                                  vx=command.vx, vy=command.vy)
