"""A sampling planner in velocity space over the tracks' predicted motion (not in the paper).

Each frame it scores a fan of constant setpoints (``headings`` directions at three speeds,
standing still, and straight at the waypoint) by rolling the robot out over ``horizon``
with its own model (the kinematic robot takes the setpoint at once; the rover reaches it
within ``ugv.max_acceleration`` and ``ugv.max_yaw_rate``), kept inside the map as the
world keeps it. Every confirmed track moves from its sensor frame on at its own velocity
and at the acceleration fitted on its velocity history (ugv_planner/track_motion.py) for
``accel_horizon`` s, its speed held to the obstacles' limit, mirrored at the map's borders
as the world moves obstacles (Sec. II-B). A track whose velocity is uncertain (σ_v > 0)
moves on from now at ``velocity_scale`` of that motion: its filtered velocity carries the
sensor's noise, and a prediction that follows it in full sends the predicted centres
jumping from frame to frame. A track is a growing disc: the two radii plus ``margin``,
plus ``z`` standard deviations of its position and velocity covariance (the uncertainty
the paper's planner ignores), plus ``0.5 accel τ²`` for a change of segment the fit cannot
foresee; τ counts from the sensor frame, so late tracks grow; and by ``stale`` x
``0.5 A age²``, what an obstacle at its acceleration limit A can have done since its
sensor frame. With ``scenarios`` set, a noisy track is five discs without the velocity's
spread instead, its velocity moved by ± ``scenarios`` σ_v / √2 along x and y, charged by
their mean intrusion. With ``branches`` set, a setpoint is held for ``branch_time`` only
and then scored by its best continuation (the waypoint, standing still, or one of the
headings at cruise speed): a contingency rollout, for a robot that cannot undo a setpoint
at once. The knobs that depend on how the robot moves (``margin``, ``velocity_scale``,
``branches``, ``stale``, ``scenarios``) are the kinematic robot's at the top of
``[planner.params]`` and the rover's in ``[planner.params.rover]``.
Score = implied arrival time (when the rollout reaches the goal, else the horizon plus the
remaining distance at cruise speed) + ``risk`` x the discounted depth of every intrusion
into a disc + ``smooth`` x the change from the last setpoint; a setpoint whose first frame
touches a body (swept) is excluded. The plan record names the most intruded track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

from protocol.border import fold
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap
from ugv_planner.params import check_bounds
from ugv_planner.planner import Capability
from ugv_planner.sampling_kernel import (
    arrival_time,
    compiled,
    disc_depth,
    disc_radii,
    first_frame_gap,
    kinematic_rollout,
    mean_of_sets,
    predicted_centres,
    rover_rollout,
    weighted_sum,
)
from ugv_planner.terrain_view import (
    TerrainFollower,
    TerrainView,
    reach_step,
    terrain_cost,
    unseen_cost,
)
from ugv_planner.track_motion import AccelerationEstimator
from ugv_planner.velocity_space import (
    FloatArray,
    Obstacles,
    candidate_velocities,
    obstacles_now,
)

__all__ = ["UNSEEN_RISK", "ModelKnobs", "SamplingParams", "SamplingPlanner"]

ComplexArray = NDArray[np.complex128]


UNSEEN_RISK = 1.0
"""A rollout onto ground the drone has not seen (``see_unseen``) costs what a walker's
disc intruding this many robot radii into it now costs: a risk weighed against a
walker's, not a wall (kept off it, the waiting robot was hit by walkers it could have
stepped away from onto ground that was free)."""

_MODEL_FIELDS = ("margin", "velocity_scale", "branches", "stale", "scenarios")


@dataclass(frozen=True, slots=True)
class ModelKnobs:
    """``[planner.params.rover]`` of ``sampling``: the knobs that depend on how the robot
    moves, with the rover's defaults. A rover cannot undo a setpoint within a frame, so it
    keeps more clearance and weighs where a noisy track may go (measured in
    docs/results/planners/, the ``rover-sampling-*`` summaries)."""

    margin: float = 0.35
    """Clearance beyond contact that every disc keeps (m): it cannot dodge within a frame,
    so it keeps more than the kinematic robot."""
    velocity_scale: float = 0.6
    """A track with velocity uncertainty (σ_v > 0) is predicted on from now at this fraction
    of its filtered velocity and fitted acceleration (1 = as filtered; ideal tracks are
    never scaled): below 1 the prediction weighs the velocity's noise against the
    obstacles' speeds, and a setpoint that cannot be undone at once follows it less."""
    branches: int = 0
    """Continuation headings tried after ``branch_time`` (0 = every setpoint held for the
    whole horizon): a contingency rollout judges a setpoint by the best way on from where it
    leads. Off by default: it costs several times the planning time."""
    stale: float = 1.0
    """Every disc also grows by this multiple of 0.5 A age², the farthest an obstacle at its
    acceleration limit A can have strayed from its track's motion since the sensor frame,
    ``age`` s ago (0 without latency, so only late tracks grow)."""
    scenarios: float = 3.0
    """0 = off. Instead of growing each disc by the velocity's covariance, predict every
    noisy track five times, at its velocity and moved by ± ``scenarios`` σ_v / √2 along x
    and along y, and charge the mean intrusion of the five: a track is charged where its
    velocity may take it rather than as one wide disc. Contingency rollouts (``branches``)
    keep the grown discs."""

    def __post_init__(self) -> None:
        try:
            check_bounds(self, non_negative=_MODEL_FIELDS)
        except ValueError as exc:  # named as the registry names it: planner.params.rover.<key>
            raise ValueError(f"rover.{exc}") from None


@dataclass(frozen=True, slots=True)
class SamplingParams:
    """``[planner.params]`` of ``sampling``; the rover's own knobs in ``rover``. The
    measured effect of each knob is in docs/results/planners/."""

    MOVED: ClassVar[dict[str, str]] = {f"rover_{name}": f"rover.{name}"
                                       for name in _MODEL_FIELDS}
    """The per-model twins that became the ``rover`` sub-table."""

    horizon: float = 1.5
    """Rollout length (s)."""
    step: float = 0.1
    """Rollout resolution (s)."""
    headings: int = 32
    """Directions of the fan, each at three speeds."""
    z: float = 1.0
    """Standard deviations of the track covariance added to a disc."""
    accel: float = 0.3
    """Unmodelled obstacle acceleration (m/s²) that grows each disc by 0.5 accel τ²."""
    risk: float = 20.0
    """Cost of one metre of intrusion, at τ = 0 (s/m)."""
    discount: float = 0.8
    """Intrusion cost weight lost per second of look-ahead (fraction, per s)."""
    smooth: float = 0.05
    """Cost of changing the setpoint (s per m/s)."""
    accel_window: int = 4
    """Sensor frames of velocity history a track's acceleration is fitted on
    (ugv_planner/track_motion.py); 0 = constant-velocity prediction."""
    accel_horizon: float = 1.0
    """Time from the sensor frame (s) over which the fitted acceleration is extrapolated;
    constant velocity after it (a segment lasts 1-3 s, so the acceleration seen now
    rarely holds much longer)."""
    escape_ways: int = 1
    """A branched setpoint scores the mean of its ``escape_ways`` best ways on: one that
    leaves a single narrow escape counts for less than one that leaves several."""
    branch_time: float = 0.5
    """When the continuations start (s): the setpoint is held this long, then the best of
    ``branches`` headings at cruise speed, standing still and straight at the waypoint."""
    margin: float = 0.2
    """Kinematic robot: clearance beyond contact that every disc keeps (m)."""
    velocity_scale: float = 0.6
    """Kinematic robot: a noisy track's predicted fraction of its motion from now on, as
    ``rover.velocity_scale``; it matters most with latency (docs/results/planners/)."""
    branches: int = 0
    """Kinematic robot: continuation headings after ``branch_time`` (0 = none), as
    ``rover.branches``."""
    stale: float = 0.0
    """Kinematic robot: disc growth by 0.5 A age², as ``rover.stale``; off, since it can
    dodge within a frame."""
    scenarios: float = 0.0
    """Kinematic robot: velocity scenarios instead of the grown discs, as
    ``rover.scenarios``; off."""
    rover: ModelKnobs = field(default_factory=ModelKnobs)
    """The same five knobs for ``ugv.model = "rover"`` (``[planner.params.rover]``)."""

    def __post_init__(self) -> None:
        check_bounds(self, positive=("horizon", "step", "branch_time"),
                     non_negative=("z", "accel", "risk", "smooth", "accel_horizon",
                                   *_MODEL_FIELDS),
                     at_least={"headings": 4, "escape_ways": 1})
        if self.step > self.horizon:
            raise ValueError(f"step: must be <= horizon ({self.horizon}), got {self.step}")
        if not 0 <= self.discount < 1:
            raise ValueError(f"discount: must be in [0, 1), got {self.discount}")
        if self.branch_time >= self.horizon:
            raise ValueError(f"branch_time: must be < horizon ({self.horizon}), "
                             f"got {self.branch_time}")
        if self.accel_window == 1 or self.accel_window < 0:
            raise ValueError(f"accel_window: must be 0 (off) or >= 2, got {self.accel_window}")

    def knobs(self, model: str) -> ModelKnobs:
        """The robot model's knobs: ``rover`` for the rover, the top-level ones otherwise."""
        if model == "rover":
            return self.rover
        return ModelKnobs(self.margin, self.velocity_scale, self.branches, self.stale,
                          self.scenarios)


class SamplingPlanner:
    """Scores constant setpoints by predicted arrival time and predicted intrusion."""

    Params = SamplingParams
    capabilities: ClassVar[frozenset[Capability]] = frozenset({Capability.TERRAIN})

    def __init__(self, scenario: Scenario, params: SamplingParams) -> None:
        self._p = params
        self._knobs = knobs = params.knobs(scenario.ugv.model)
        self._speed = scenario.planner.speed
        self._robot_radius = scenario.ugv.radius
        u = scenario.ugv
        self._rover = (None if u.model == "kinematic"
                       else (u.max_acceleration, u.max_yaw_rate, u.max_speed))
        self._route = TerrainFollower(scenario.waypoints, scenario.ugv.goal_tolerance)
        self._fan = candidate_velocities(self._speed, params.headings, (1.0, 0.6, 0.3))
        self._branches = knobs.branches
        self._branch_step = int(round(params.branch_time / params.step))
        ways = candidate_velocities(self._speed, max(self._branches, 1), (1.0,))
        self._ways = ways[:, 0] + 1j * ways[:, 1]  # the continuations, standing still last
        steps = np.arange(1, int(round(params.horizon / params.step)) + 1)
        self._tau: FloatArray = (steps * params.step).astype(np.float64)
        self._weight = np.power(1.0 - params.discount, self._tau)
        self._last = np.zeros(2)
        self._size = np.array([scenario.map.width, scenario.map.height])
        o = scenario.obstacles
        self._obstacle_speed = o.max_speed
        self._obstacle_accel = o.max_acceleration
        self._accel = (AccelerationEstimator(o.max_acceleration, params.accel_window)
                       if params.accel_window else None)
        self._terrain: TerrainView | None = None
        self._unseen: TerrainView | None = None
        compiled()  # the loops compiled (or loaded) and checked before the first frame

    def follow(self, waypoints: tuple[tuple[float, float], ...]) -> None:
        """A new global path (a replan): its first waypoint is next; the last setpoint and
        the obstacles' acceleration window are kept, so the replan does not restart them."""
        self._route = TerrainFollower(tuple(waypoints), self._route.tolerance)

    def see_terrain(self, terrain: TerrainMap) -> None:
        """Reject rollouts into the static map from now on (ugv_planner/terrain_view.py)."""
        self._terrain = TerrainView(terrain, self._robot_radius + 0.02) if terrain.items else None

    def see_unseen(self, terrain: TerrainMap) -> None:
        """Ground the drone has not looked at yet (the keeper's while it waits for a map,
        ugv_planner/drone_path.py): a rollout into it costs ``UNSEEN_RISK`` robot radii of
        intrusion at ``risk`` (discounted from its first point inside) and is never
        blocked, so the robot steps onto it to get out of a walker's way and not
        otherwise."""
        self._unseen = (TerrainView(terrain, self._robot_radius + 0.02) if terrain.items
                        else None)

    def plan(self, tracks: TrackList, ugv: VehicleState, tick: int,
             t: float) -> tuple[VelocityCommand, PlanState]:
        """The lowest-cost setpoint of the fan (straight at the waypoint added to it)."""
        target = self._route.target(ugv, self._terrain)  # a bend held while the leg on is shut
        if target is None:
            self._last = np.zeros(2)
            return _outputs(tick, t, self._last, -1, self._route.index)
        robot, g, reach = np.array([ugv.x, ugv.y]), np.array(target[0]), target[1]
        heading = g - robot
        straight = heading * (self._speed / max(float(np.hypot(*heading)), 1e-9))
        candidates = np.concatenate((straight[None, :], self._fan))
        roll = self._paths(robot, np.array([ugv.vx, ugv.vy]), candidates, g)
        split = roll.ways
        d = candidates - self._last
        change = self._p.smooth * np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
        cost = self._arrival(roll.whole(), g, reach) + (change if split == 1 else
                                                        np.repeat(change, split))
        if self._terrain is not None:
            whole = roll.whole()
            cost = cost + terrain_cost(self._terrain, whole, self._weight,
                                       reach_step(whole, g, reach))
        if self._unseen is not None:
            charge = UNSEEN_RISK * self._robot_radius * self._p.risk
            cost = cost + unseen_cost(self._unseen, roll.whole(), self._weight, charge)
        obstacles = obstacles_now(tracks, t)
        deepest = None
        if obstacles.count:
            t_sensor = tracks.source_t
            accel = (np.zeros_like(obstacles.v) if self._accel is None else
                     self._accel.update(obstacles.ids, t_sensor, obstacles.v, obstacles.sigma_v))
            intrusion, blocked, deepest = self._intrusion(robot, roll, obstacles, accel,
                                                          t - t_sensor)
            cost = cost + intrusion + np.where(blocked, 1e6, 0.0)
        # each setpoint by the best way on after it (one way when there are no branches)
        choice, rollout = _choose(cost.reshape(len(candidates), split), self._p.escape_ways)
        nearest = -1
        if deepest is not None:
            nearest = int(obstacles.ids[deepest.track(rollout)])
        self._last = candidates[choice]
        return _outputs(tick, t, self._last, nearest, self._route.index)

    def _paths(self, robot: FloatArray, v0: FloatArray, candidates: FloatArray,
               goal: FloatArray) -> Rollouts:
        """Each candidate held for the horizon or, with branches, held for ``branch_time``
        and then each of the continuations."""
        p0 = np.full(len(candidates), complex(robot[0], robot[1]))
        v = np.full(len(candidates), complex(v0[0], v0[1]))
        target = candidates[:, 0] + 1j * candidates[:, 1]
        if not self._branches:
            points, _ = self._rollout(p0, v, target, self._tau.size)
            return Rollouts(points, None, 1)
        head, v = self._rollout(p0, v, target, self._branch_step)
        end = head[:, -1]
        heading = (goal[0] + 1j * goal[1]) - end
        straight = heading * (self._speed / np.maximum(np.abs(heading), 1e-9))
        ways = np.concatenate((straight[:, None],
                               np.broadcast_to(self._ways, (end.size, self._ways.size))), axis=1)
        b = ways.shape[1]
        tail, _ = self._rollout(np.repeat(end, b), np.repeat(v, b), ways.ravel(),
                                self._tau.size - self._branch_step)
        return Rollouts(head, tail, b)

    def _rollout(self, p: ComplexArray, v: ComplexArray, target: ComplexArray,
                 steps: int) -> tuple[ComplexArray, ComplexArray]:
        """Robot centres ``(M, steps)`` (complex x + iy) after each step of ``step`` s for
        each held setpoint, kept in the map, and the velocities they end with.

        Kinematic: p = p0 + v τ. Rover, step by step as its autopilot flies it
        (ugv_planner/sampling_kernel.py's ``rover_rollout``).
        """
        width, height = float(self._size[0]), float(self._size[1])
        h = self._p.step
        if self._rover is None and compiled():
            return kinematic_rollout(p, target, steps, h, width, height), target
        if self._rover is None:
            free = p[:, None] + target[:, None] * (h * np.arange(1, steps + 1))
            kept: ComplexArray = (np.clip(free.real, 0.0, width)
                                  + 1j * np.clip(free.imag, 0.0, height))
            return kept, target
        a_max, w_max, v_max = self._rover
        return rover_rollout(p, v, target, steps, h, a_max, math.cos(w_max * h),
                             math.sin(w_max * h), v_max, width, height)

    def _arrival(self, paths: ComplexArray, goal: FloatArray, reach: float) -> FloatArray:
        """Implied arrival time (s): when the rollout comes within ``reach`` of the goal,
        else the horizon plus the remaining distance at cruise speed."""
        if compiled():
            return arrival_time(paths, float(goal[0]), float(goal[1]), self._tau, reach,
                                self._speed)
        dx, dy = paths.real - goal[0], paths.imag - goal[1]
        remaining = np.sqrt(dx * dx + dy * dy)  # (m, k), as the norm of (dx, dy) sums it
        reached = remaining <= reach
        first = np.where(reached.any(axis=1), self._tau[reached.argmax(axis=1)], np.inf)
        out: FloatArray = np.minimum(first, self._tau[-1] + remaining[:, -1] / self._speed)
        return out

    def _predict(self, obstacles: Obstacles, accel: FloatArray, age: float) -> FloatArray:
        """Free centres ``(k, n, 2)`` at each look-ahead τ: from the sensor frame (``age``
        s ago) at constant acceleration for ``accel_horizon``, then constant velocity, the
        speed held to the obstacles' limit (trapezoidal steps)."""
        seen = np.concatenate(([0.0, age], age + self._tau))  # (k + 2,)
        pushed = np.minimum(seen, self._p.accel_horizon)
        v = obstacles.v[None, :, :] + accel[None, :, :] * pushed[:, None, None]
        speed = np.sqrt(v[..., :1] * v[..., :1] + v[..., 1:] * v[..., 1:])
        v = v * np.minimum(1.0, self._obstacle_speed / np.maximum(speed, 1e-12))
        step = np.diff(seen)[:, None, None]
        moved = np.cumsum(0.5 * (v[1:] + v[:-1]) * step, axis=0)  # from the sensor frame
        start = obstacles.p - obstacles.v * age  # the sensor-frame centre
        # from now on (moved[0] is now) a noisy track moves at a fraction of its motion
        slower = (1.0 - self._gain(obstacles))[None, :, None]
        out: FloatArray = start[None] + moved[1:] - slower * (moved[1:] - moved[0])
        return out

    def _gain(self, obstacles: Obstacles) -> FloatArray:
        """Each track's velocity scale: ``velocity_scale`` if its velocity is uncertain."""
        out: FloatArray = np.where(obstacles.sigma_v > 0.0, self._knobs.velocity_scale, 1.0)
        return out

    def _intrusion(self, robot: FloatArray, roll: Rollouts, obstacles: Obstacles,
                   accel: FloatArray, age: float
                   ) -> tuple[FloatArray, NDArray[np.bool_], Intrusions]:
        """Discounted intrusion cost and first-frame contact per rollout ``(m b,)``, and the
        intrusions that name a rollout's deepest-intruded track. The held part of a
        candidate is scored once for all its continuations."""
        p = self._p
        age = max(age, 0.0)
        centres = self._centres(obstacles, accel, age)
        touch = obstacles.radius + self._robot_radius
        knobs = self._knobs
        # what an obstacle at its limit can have done since the sensor frame
        stale = knobs.stale * 0.5 * self._obstacle_accel * age * age
        o = obstacles

        def radii(with_velocity: bool) -> FloatArray:  # (k, n)
            return disc_radii(o.radius, o.sigma_p, o.sigma_v, self._tau, age,
                              self._robot_radius, stale, knobs.margin, p.z, p.accel,
                              with_velocity)
        k1 = roll.head.shape[1]
        c = knobs.scenarios
        if c and roll.tail is None and (obstacles.sigma_v > 0.0).any():
            # the disc without the velocity's spread, which the scenarios stand for
            depth = self._scenario_depth(roll.head, centres, radii(False), obstacles, accel,
                                         age, c)
        else:
            depth = disc_depth(roll.head, centres[:k1], radii(True)[:k1])  # (m, k1, n)
        cost = p.risk * weighted_sum(depth, self._weight[:k1])
        rest = None
        if roll.tail is not None:
            rest = disc_depth(roll.tail, centres[k1:], radii(True)[k1:])
            cost = (np.repeat(cost, roll.ways)
                    + p.risk * weighted_sum(rest, self._weight[k1:]))
        first = self._first_frame_gap(robot, roll.head[:, 0], obstacles)
        blocked: NDArray[np.bool_] = np.asarray((first < touch + 0.02).any(axis=1))
        if roll.ways > 1:
            blocked = np.repeat(blocked, roll.ways)
        return cost, blocked, Intrusions(depth, rest, roll.ways)

    def _centres(self, obstacles: Obstacles, accel: FloatArray, age: float) -> ComplexArray:
        """Predicted centres ``(k, n)`` as complex x + iy, mirrored at the borders as the
        world moves obstacles (Sec. II-B): |path - centre| is then one abs over (m, k, n)."""
        if compiled():
            return predicted_centres(obstacles.p, obstacles.v, accel, obstacles.radius,
                                     self._gain(obstacles), self._tau, age,
                                     self._p.accel_horizon, self._obstacle_speed,
                                     float(self._size[0]), float(self._size[1]))
        folded = _mirror(self._predict(obstacles, accel, age),
                         obstacles.radius[None, :, None], self._size)
        out: ComplexArray = folded[..., 0] + 1j * folded[..., 1]
        return out

    def _scenario_depth(self, head: ComplexArray, centres: ComplexArray, core: FloatArray,
                        obstacles: Obstacles, accel: FloatArray, age: float,
                        c: float) -> FloatArray:
        """Mean intrusion ``(m, k, n)`` into discs of radius ``core`` around the predicted
        centres and around four more predictions, the velocity moved by ± c σ_v / √2 on
        each axis (from the sensor frame on); the four are predicted as one ``4 n`` set."""
        n = len(obstacles.radius)
        start = obstacles.p - obstacles.v * age
        shift = c * obstacles.sigma_v / math.sqrt(2.0)
        v = np.repeat(obstacles.v[None], 4, axis=0)  # (4, n, 2): +x, -x, +y, -y
        for j, (axis, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
            v[j, :, axis] += sign * shift
        moved = Obstacles((start[None] + v * age).reshape(-1, 2), v.reshape(-1, 2),
                          np.tile(obstacles.radius, 4), np.tile(obstacles.sigma_p, 4),
                          np.tile(obstacles.sigma_v, 4), np.tile(obstacles.ids, 4))
        every = np.concatenate((centres, self._centres(moved, np.tile(accel, (4, 1)), age)),
                               axis=1)  # (k, 5 n)
        return mean_of_sets(disc_depth(head, every, np.tile(core, (1, 5))), n)

    def _first_frame_gap(self, robot: FloatArray, end: ComplexArray,
                         obstacles: Obstacles) -> FloatArray:
        """Closest centre distance during the first rollout step ``(m, n)`` (swept): with
        d = p_o - p_r and e the obstacle's step less the robot's, at s = clip(-d·e / |e|²)."""
        gain = self._gain(obstacles) * self._p.step
        if compiled():
            return first_frame_gap(float(robot[0]), float(robot[1]), end, obstacles.p,
                                   obstacles.v, gain)
        dx, dy = obstacles.p[:, 0] - robot[0], obstacles.p[:, 1] - robot[1]  # (n,)
        ex = (obstacles.v[:, 0] * gain)[None, :] - (end.real - robot[0])[:, None]  # (m, n)
        ey = (obstacles.v[:, 1] * gain)[None, :] - (end.imag - robot[1])[:, None]
        s = np.clip(-(dx * ex + dy * ey) / ((ex * ex + ey * ey) + 1e-12), 0.0, 1.0)
        gx, gy = dx + s * ex, dy + s * ey
        out: FloatArray = np.sqrt(gx * gx + gy * gy)
        return out


def _choose(cost: FloatArray, escape_ways: int) -> tuple[int, int]:
    """The setpoint with the lowest score ``(m, ways)`` (its best way on, or the mean of its
    ``escape_ways`` best) and the rollout of its best way on."""
    ways = cost.shape[1]
    if ways == 1:
        choice = int(np.argmin(cost[:, 0]))
        return choice, choice
    keep = min(escape_ways, ways)
    score = (cost.min(axis=1) if keep == 1 else
             np.partition(cost, keep - 1, axis=1)[:, :keep].mean(axis=1))
    choice = int(np.argmin(score))
    return choice, choice * ways + int(cost[choice].argmin())


def _mirror(free: FloatArray, radius: FloatArray, size: FloatArray) -> FloatArray:
    """Free positions folded into [r, size - r] per axis (the world's mirroring)."""
    return fold(free, radius, size - radius)[0]


class Rollouts(NamedTuple):
    """Robot centres (complex x + iy) at each τ: ``head`` ``(m, k1)`` for each candidate
    held, and ``tail`` ``(m ways, k - k1)`` for each way on after it (``None``: held for
    the whole horizon, ``ways = 1``)."""

    head: ComplexArray
    tail: ComplexArray | None
    ways: int

    def whole(self) -> ComplexArray:
        if self.tail is None:
            return self.head
        return np.concatenate((np.repeat(self.head, self.ways, axis=0), self.tail), axis=1)


class Intrusions(NamedTuple):
    """The depths ``(m, k1, n)`` of the held parts and ``(m ways, k - k1, n)`` of the ways
    on (``None``: no branches): the deepest track is summed for the chosen rollout only."""

    head: FloatArray
    tail: FloatArray | None
    ways: int

    def track(self, rollout: int) -> int:
        """Index of the track with the largest summed intrusion along ``rollout``."""
        reach = self.head[rollout // self.ways].sum(axis=0)  # (n,)
        if self.tail is not None:
            reach = reach + self.tail[rollout].sum(axis=0)
        return int(reach.argmax())


def _real(points: ComplexArray) -> FloatArray:
    out: FloatArray = np.stack((points.real, points.imag), axis=-1)
    return out


def _outputs(tick: int, t: float, velocity: FloatArray, obstacle: int,
             waypoint_index: int) -> tuple[VelocityCommand, PlanState]:
    vx, vy = float(velocity[0]), float(velocity[1])
    return (VelocityCommand(tick, t, vx, vy),
            PlanState(tick=tick, t=t, case=0, most_critical_obstacle=obstacle,
                      waypoint_index=waypoint_index, vx=vx, vy=vy))
