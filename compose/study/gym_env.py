"""``Cosim-v0``: one episode of a scenario as a Gymnasium environment.

The same world, sensor and tracker as every other run, in-process: each step is one frame
of the in-process runner, with the agent's action in the planner's place (the velocity
setpoint passes through the float32 MAVLink rounding, as a planner's would).
``reset(seed=s)`` replays the world of scenario seed ``s`` bit for bit. The observation is
built from what a planner sees (tracks and the UGV's own state), never from truth, by
:class:`compose.study.policy.ObservationSpec`, so a trained policy runs unchanged as a planner
(:class:`compose.study.policy.PolicyPlanner`).

Observation (``K = max_tracks``, map frame, SI units, float32; positions bounded by
twice the map's larger side, velocities by ten times the fastest body, clipped beyond):

- ``ugv``: (4,) x, y, vx, vy of the UGV;
- ``goal``: (2,) the current waypoint minus the UGV position;
- ``tracks``: (K, 5) per confirmed track, nearest first: x, y relative to the UGV, vx,
  vy, radius; zero rows past the last track;
- ``mask``: (K,) 1 for a row that holds a track.

Action: (2,) the velocity setpoint in units of V = ``ugv.max_speed``, in [-1, 1] each
(v = V a, m/s); the autopilot limits its norm to V.

Reward (:class:`Reward`, every weight configurable): ``goal`` on reaching the last
waypoint, ``-collision`` on a collision, ``-time`` per frame, and ``-clearance`` per metre
that the closest body-to-body gap falls short of ``clearance_margin`` on that frame (the
gap is measured on truth: the reward is the trainer's, not the robot's). Terminated on
success or collision, truncated on the scenario's timeout.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from compose.study.policy import ObservationSpec, setpoint_of
from protocol.mavlink import as_received, as_received_command
from protocol.messages import TrackList, WorldTruth
from protocol.scenario import Scenario, load_scenario, with_overrides
from uav_observer import make_observer
from ugv_planner.waypoints import advance_waypoint
from world_sim import World

__all__ = ["ENV_ID", "CosimEnv", "Reward", "observation_space", "register_envs"]

ENV_ID = "Cosim-v0"
PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper.toml"


@dataclass(frozen=True, slots=True)
class Reward:
    """Reward weights (see the module docstring)."""

    goal: float = 1.0
    collision: float = 1.0
    time: float = 0.01
    clearance: float = 0.1
    clearance_margin: float = 0.25
    """Gap (m) below which the clearance penalty starts."""


def observation_space(spec: ObservationSpec) -> spaces.Dict:
    """The Gymnasium space of ``spec.observe``."""
    boxes = {key: spaces.Box(low, high, dtype=np.float32)
             for key, (low, high) in spec.bounds().items()}
    return spaces.Dict({**boxes, "mask": spaces.MultiBinary(spec.max_tracks)})


class CosimEnv(gymnasium.Env[dict[str, np.ndarray], np.ndarray]):
    """One episode of ``scenario`` per ``reset``; the agent is the UGV's planner."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario: str | Path | Scenario | None = None,
                 overrides: Mapping[str, Any] | None = None, max_tracks: int = 16,
                 reward: Reward | None = None, render_mode: str | None = None) -> None:
        base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario or PAPER)
        self.scenario = with_overrides(base, overrides) if overrides else base
        self.max_tracks = max_tracks
        self.reward_weights = reward or Reward()
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: only 'rgb_array' is offered")
        self.render_mode = render_mode
        self.observation_spec = ObservationSpec.of(self.scenario, max_tracks)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = observation_space(  # type: ignore[assignment]
            self.observation_spec)
        self._episode: Scenario = self.scenario
        self._world: World | None = None
        self._truths: list[WorldTruth] = []
        self._tracks: list[TrackList] = []

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start the episode of scenario seed ``seed`` (default: the scenario's own)."""
        super().reset(seed=seed)
        self._episode = self.scenario if seed is None else with_overrides(
            self.scenario, {"seed": int(seed)})
        self._world = World(self._episode)
        self._observer = make_observer(self._episode)
        self._waypoint = 0
        self._truths, self._tracks = [], []
        return self._observe(self._world.truth), {"tick": 0}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool,
                                                dict[str, Any]]:
        """One frame with ``action`` as the velocity setpoint."""
        if self._world is None or self._world.done:
            raise RuntimeError("call reset() first: the episode is over or never began")
        truth = self._world.truth
        command = setpoint_of(action, self._episode.ugv.max_speed, truth.tick, truth.t)
        truth, _ = self._world.step(as_received_command(command))
        outcome = self._world.outcome
        obs = self._observe(truth)
        w = self.reward_weights
        gap = min((math.hypot(o.x - truth.ugv.x, o.y - truth.ugv.y) - o.radius
                   - self._episode.ugv.radius for o in truth.obstacles), default=math.inf)
        reward = -w.time - w.clearance * max(0.0, w.clearance_margin - gap)
        reward += w.goal if outcome == "success" else 0.0
        reward -= w.collision if outcome == "collision" else 0.0
        info = {"tick": truth.tick, "outcome": None if outcome is None else str(outcome),
                "gap": gap}
        return obs, reward, outcome in ("success", "collision"), outcome == "timeout", info

    def _observe(self, truth: WorldTruth) -> dict[str, np.ndarray]:
        # the frame loop of compose.run.inprocess: truth k -> observer -> tracks of frame k
        self._truths.append(truth)
        tracks = self._observer.update(truth.obstacles, as_received(truth.uav), truth.tick,
                                       truth.t)
        self._tracks.append(tracks)
        ugv = as_received(truth.ugv)
        waypoints = self._episode.waypoints
        self._waypoint = advance_waypoint(self._waypoint, (ugv.x, ugv.y), waypoints,
                                          self._episode.ugv.goal_tolerance)
        return self.observation_spec.observe(tracks, ugv, waypoints[self._waypoint])

    def render(self) -> np.ndarray | None:
        """The episode picture so far (as ``cosim run --plot`` draws it), as RGB pixels."""
        if self.render_mode != "rgb_array" or not self._truths:
            return None
        import matplotlib.pyplot as plt

        from compose.record.plot import episode_figure

        tracked = self._episode.sensor.perception == "tracker"
        fig = episode_figure(self._episode, self._truths,
                             tracks=self._tracks if tracked else ())
        fig.canvas.draw()
        rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]
        plt.close(fig)
        return rgb


def register_envs() -> None:
    """Register ``Cosim-v0`` (also the ``gymnasium.envs`` entry point of this package)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="compose.study.gym_env:CosimEnv")


register_envs()
