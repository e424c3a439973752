"""Obstacle trajectories: chains of quadratic segments mirrored at the border (Sec. II-B).

Each obstacle moves on a *free* trajectory in the unbounded plane: a chain of 2nd-order
polynomial segments x(t), y(t) (constant acceleration per segment), each within the speed
limit V of Eq. (3) and the acceleration limit A of Eq. (4), continuous in position and
velocity with the previous one. Its position in the map is the free position folded into
the map, so the trajectory is mirrored at the border like a billiard ball.

Ambiguity resolved here: the paper says the trajectory "takes a symmetrical path on the
map, similar to the snake game"; docs/paper.md reads that as *mirrored*, so we reflect (not
wrap around). Reflection maps the free velocity and acceleration by a sign flip per axis,
so it preserves |v| and |a|: Eqs. (3)-(4) hold everywhere except at the instant of a
bounce, where the velocity component normal to the border changes sign.

Determinism: obstacle i draws everything from its own generator
``numpy.random.default_rng([seed, 0, i])``, so its motion does not depend on the obstacle
count, the robot, the planner or the sensor. The segments are drawn lazily as time
advances; the trajectory is nevertheless a pure function of (seed, i, t), because each
obstacle's draws happen in the same order whatever times are queried.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from protocol.border import fold
from protocol.errors import ScenarioError
from protocol.scenario import ObstacleConfig, Scenario

if TYPE_CHECKING:
    from world_sim.bounce import TerrainBounce

__all__ = [
    "START_ATTEMPTS",
    "ObstacleField",
    "ObstacleTrajectory",
    "Segment",
    "draw_segment",
    "draw_start",
    "mirror",
    "obstacle_rng",
]

FloatArray = NDArray[np.float64]

START_ATTEMPTS = 1000
"""Rejection-sampling draws for a start position before giving up."""


@dataclass(frozen=True, slots=True)
class Segment:
    """One quadratic piece of a free trajectory, valid for t0 <= t < t1 (s).

    p(t) = p0 + v0 (t - t0) + a (t - t0)² / 2, with |v| <= V (Eq. 3), |a| <= A (Eq. 4).
    Positions in m, velocities in m/s, accelerations in m/s², each ``(2,)``.
    """

    t0: float
    t1: float
    p0: FloatArray
    v0: FloatArray
    a: FloatArray
    v1: FloatArray
    """Velocity at t1: the next segment's v0 (exactly, so speeds never drift)."""

    @property
    def p1(self) -> FloatArray:
        """Position at t1: p0 + (v0 + v1) T / 2, exact for constant acceleration."""
        # per coordinate in floats: numpy's operations on the (2,) arrays, in their order
        half, duration = 0.5, self.t1 - self.t0
        (px, py), (ux, uy), (wx, wy) = self.p0.tolist(), self.v0.tolist(), self.v1.tolist()
        return np.array([px + half * (ux + wx) * duration, py + half * (uy + wy) * duration])


def obstacle_rng(seed: int, index: int) -> np.random.Generator:
    """Obstacle ``index``'s own generator, independent of every other random source."""
    if seed < 0:
        raise ScenarioError(f"seed: {seed!r} must be >= 0 (numpy SeedSequence)")
    return np.random.default_rng([seed, 0, index])


def _uniform_disc(rng: np.random.Generator, radius: float) -> tuple[float, float]:
    # uniform in the disc |v| <= radius: r = R sqrt(u), angle uniform
    r = radius * math.sqrt(rng.random())
    angle = 2.0 * math.pi * rng.random()
    return r * math.cos(angle), r * math.sin(angle)


def draw_segment(
    rng: np.random.Generator, t0: float, p0: FloatArray, v0: FloatArray, cfg: ObstacleConfig
) -> Segment:
    """Draw the next segment: aim at a new velocity v1 in the disc |v| <= V (Eqs. 3-4).

    T ~ U(segment_duration); a = (v1 - v0) / T; when |a| > A the segment is lengthened to
    T = |v1 - v0| / A. Along the segment v(t) is a convex combination of v0 and v1, so
    |v(t)| <= V whenever |v0|, |v1| <= V.
    """
    lo, hi = cfg.segment_duration
    duration = float(rng.uniform(lo, hi))
    v1x, v1y = _uniform_disc(rng, cfg.max_speed)
    # in floats: the (2,) arrays' operations element by element (a frame's draws are
    # many and small, where numpy's per-call cost was most of theirs)
    v0x, v0y = v0.tolist()
    dvx, dvy = v1x - v0x, v1y - v0y
    change = math.hypot(dvx, dvy)
    duration = max(duration, change / cfg.max_acceleration)
    return Segment(t0=t0, t1=t0 + duration, p0=p0, v0=v0,
                   a=np.array([dvx / duration, dvy / duration]), v1=np.array([v1x, v1y]))


def draw_start(
    rng: np.random.Generator, lo: FloatArray, hi: FloatArray,
    keep_out: FloatArray, clearance: float, free: Callable[[FloatArray], bool] | None = None,
) -> FloatArray:
    """Rejection-sample a centre uniform in [lo, hi] at least ``clearance`` from ``keep_out``
    (and, with terrain, where ``free`` says the body is out of it).

    ``keep_out`` is ``(m, 2)``: the UGV start and every waypoint.
    """
    for _ in range(START_ATTEMPTS):
        p = rng.uniform(lo, hi)
        if ((keep_out.size == 0 or np.min(np.hypot(*(keep_out - p).T)) >= clearance)
                and (free is None or free(p))):
            return p
    raise ScenarioError(
        f"obstacles.start_clearance: a centre distance of {clearance!r} m (the clearance plus "
        f"both radii) leaves no room for an "
        f"obstacle start after {START_ATTEMPTS} draws; lower it or enlarge the map"
    )


class ObstacleTrajectory:
    """One obstacle's free trajectory; segments are drawn lazily as time advances."""

    def __init__(self, rng: np.random.Generator, p0: FloatArray, cfg: ObstacleConfig,
                 bounce: Callable[[Segment], list[Segment]] | None = None) -> None:
        # initial speed uniform in [0, V], direction uniform
        speed = cfg.max_speed * rng.random()
        heading = 2.0 * math.pi * rng.random()
        v0 = np.array([speed * math.cos(heading), speed * math.sin(heading)])
        self._rng = rng
        self._cfg = cfg
        self._bounce = bounce
        self._segments: list[Segment] = []
        self._add(draw_segment(rng, 0.0, p0, v0, cfg))
        self._table: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The segments drawn so far, in time order."""
        return tuple(self._segments)

    def extend_to(self, t: float) -> None:
        """Draw segments until one covers time t (s)."""
        while t >= self._segments[-1].t1:
            last = self._segments[-1]
            self._add(draw_segment(self._rng, last.t1, last.p1, last.v1, self._cfg))

    def _add(self, segment: Segment) -> None:
        # with terrain, the drawn segment as cut and reflected at it (world_sim/terrain.py)
        if self._bounce is None:
            self._segments.append(segment)
        else:
            self._segments.extend(self._bounce(segment))

    def table(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Segment starts ``(m,)``, p0, v0 and a ``(m, 2)``, covering [0, t]."""
        self.extend_to(t)
        done = 0 if self._table is None else self._table[0].size
        if done < len(self._segments):  # only the segments drawn since are converted
            new = self._segments[done:]
            part = (np.array([g.t0 for g in new]), np.array([g.p0 for g in new]),
                    np.array([g.v0 for g in new]), np.array([g.a for g in new]))
            if self._table is not None:
                old = self._table
                part = (np.concatenate((old[0], part[0])), np.concatenate((old[1], part[1])),
                        np.concatenate((old[2], part[2])), np.concatenate((old[3], part[3])))
            self._table = part
        assert self._table is not None
        return self._table


def mirror(
    p: FloatArray, v: FloatArray, a: FloatArray, lo: FloatArray, hi: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Fold free states ``(..., 2)`` into the box [lo, hi] by reflection at its sides.

    s = (p - lo) mod 2L with L = hi - lo; x = lo + s, or lo + 2L - s (a mirrored leg,
    where velocity and acceleration flip sign). |v| and |a| are preserved.
    """
    folded, flipped = fold(p, lo, hi)
    sign = np.where(flipped, -1.0, 1.0)
    return folded, sign * v, sign * a


class ObstacleField:
    """All obstacles of a scenario, evaluated together with numpy (Sec. II-B).

    The body stays inside the map: the centre is reflected in [r, width - r] x
    [r, height - r]. Starts are uniform in that box and at least
    ``start_clearance + ugv.radius + obstacle.radius`` from the UGV start and every waypoint.
    With terrain, starts are drawn in free space too and segments bounce off terrain and
    border alike (world_sim/terrain.py), so no fold is applied.
    """

    def __init__(self, scenario: Scenario,
                 keep_out: tuple[tuple[float, float], ...] | None = None) -> None:
        # ``keep_out``: every start and waypoint of a fleet, else the scenario's own
        cfg, m = scenario.obstacles, scenario.map
        r = cfg.radius
        if not (2.0 * r < m.width and 2.0 * r < m.height):
            raise ScenarioError(f"obstacles.radius: {r!r} leaves no room inside the map")
        self.radius = r
        self.lo = np.array([r, r])
        self.hi = np.array([m.width - r, m.height - r])
        points = keep_out if keep_out is not None else (scenario.ugv.start, *scenario.waypoints)
        clear_of = np.array(points, dtype=np.float64)
        clearance = cfg.start_clearance + scenario.ugv.radius + r
        self._bounce: TerrainBounce | None = None
        if not scenario.terrain.empty:
            from world_sim.bounce import TerrainBounce  # it builds on this module's Segment

            self._bounce = TerrainBounce(scenario)
        self.trajectories: tuple[ObstacleTrajectory, ...] = tuple(
            self._make(obstacle_rng(scenario.seed, i), clear_of, clearance, cfg)
            for i in range(cfg.count)
        )

    def _make(
        self, rng: np.random.Generator, keep_out: FloatArray, clearance: float,
        cfg: ObstacleConfig,
    ) -> ObstacleTrajectory:
        if self._bounce is None:
            start = draw_start(rng, self.lo, self.hi, keep_out, clearance)
            return ObstacleTrajectory(rng, start, cfg)
        start = draw_start(rng, self.lo, self.hi, keep_out, clearance, self._bounce.is_free)
        return ObstacleTrajectory(rng, start, cfg, self._bounce.split)

    @property
    def count(self) -> int:
        """Number of obstacles n."""
        return len(self.trajectories)

    def free_sample(self, times: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Unfolded (free) positions, velocities, accelerations at ``times`` (K,): (K, n, 2)."""
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        if times.size and float(times.min()) < 0.0:
            raise ValueError("trajectory times must be >= 0")
        if not times.size or not self.count:
            shape = (times.size, self.count, 2)
            return np.empty(shape), np.empty(shape), np.empty(shape)
        horizon = float(times.max())
        # each obstacle's segment at each time, as rows of all obstacles' tables stacked;
        # the arithmetic then runs once for all of them (the same operations per element
        # as obstacle by obstacle: the same bits)
        rows = np.empty((times.size, self.count), dtype=np.intp)
        tables, offset = [], 0
        for i, trajectory in enumerate(self.trajectories):
            table = trajectory.table(horizon)
            rows[:, i] = np.searchsorted(table[0], times, side="right") - 1 + offset
            offset += table[0].size
            tables.append(table)
        t0, p0, v0, acc = (np.concatenate(column) for column in zip(*tables, strict=True))
        tau = (times[:, None] - t0[rows])[..., None]
        acc_k, v0_k = acc[rows], v0[rows]
        # p = p0 + v0 τ + a τ² / 2,  v = v0 + a τ  (one quadratic segment, Eqs. 3-4)
        p: FloatArray = p0[rows] + tau * (v0_k + 0.5 * tau * acc_k)
        v: FloatArray = v0_k + tau * acc_k
        return p, v, acc_k

    def sample(self, times: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Mirrored positions, velocities, accelerations at ``times`` (K,): each (K, n, 2)."""
        if self._bounce is not None:  # bounced at the border as at terrain already
            return self.free_sample(times)
        return mirror(*self.free_sample(times), self.lo, self.hi)

    def positions_velocities(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Centres (m) and velocities (m/s) at time t (s), each ``(n, 2)``."""
        p, v, _ = self.sample([t])
        return p[0], v[0]

    def accelerations(self, t: float) -> FloatArray:
        """Analytic accelerations (m/s²) at time t, ``(n, 2)`` (Eq. 4)."""
        out: FloatArray = self.sample([t])[2][0]
        return out
