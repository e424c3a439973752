"""How the local planners see the terrain map ("true map" mode: the map world_sim serves).

- The sampling planner rejects rollouts into terrain: a rollout point whose centre lies
  within ``ugv.radius`` (+ a small margin) of an item is inside the item grown by that
  much, tested on the prepared union of the grown items (protocol/terrain.py's cores;
  the circles' chords err on the safe side). A rollout's cost grows by
  ``TERRAIN_PENALTY`` times the discount weight of its first point inside, so a wall far
  ahead costs less than one now; one whose first point is inside is blocked.
- The paper's planner treats terrain boundary points inside the critical area as
  zero-velocity obstacles (docs/paper.md, "Terrain"): points every ``spacing`` along each
  item's outline, each a disc of radius ``spacing / 2``, so neighbouring safe zones
  overlap and a detour around one does not cut through the item behind it. Its heading
  then passes :func:`steer_clear`: a heading whose next ``GUARD_LOOKAHEAD`` runs into
  the terrain grown by the body is turned, in ``GUARD_STEP`` steps alternating sides, to
  the nearest one that does not (sliding along the wall); the robot stops if none does.
- ``vo`` takes the same boundary points, within reach of its time horizon, as
  zero-velocity obstacles; ``orca`` gives RVO2 the terrain's outlines as static obstacle
  polygons (:class:`TerrainPolygons`: counter-clockwise, as RVO2 requires; circles as
  circumscribed polygons so that the chords err on the safe side).
- The sampling planner follows its waypoints with :class:`TerrainFollower`: a bend
  waypoint reached within the goal tolerance is passed only when the straight line on
  to the next one is open, or once the robot is within ``BEND_REACH`` of the tolerance.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import shapely
from numpy.typing import NDArray

from protocol.messages import Track, TrackList, TrackStatus, VehicleState
from protocol.terrain import TerrainMap, item_geometry
from ugv_planner.global_path import inflated_terrain
from ugv_planner.velocity_space import WaypointFollower

__all__ = ["BEND_REACH", "GUARD_LOOKAHEAD", "GUARD_STEP", "TERRAIN_ID_BASE",
           "TERRAIN_PENALTY", "TerrainFollower", "TerrainPoints", "TerrainPolygons",
           "TerrainView", "reach_step", "steer_clear", "terrain_cost", "unseen_cost"]

TERRAIN_ID_BASE = 1_000_000
"""Track ids of terrain boundary points start here, clear of the observer's ids."""
TERRAIN_PENALTY = 1e3
"""Cost (s of arrival time) of a rollout that enters terrain now, discounted with τ."""
GUARD_LOOKAHEAD = 0.6
"""How far ahead (m) :func:`steer_clear` checks a heading against the grown terrain."""
GUARD_STEP = np.radians(7.5)
"""Turn (rad) between the headings :func:`steer_clear` tries, alternating sides."""
BEND_REACH = 0.5
"""Share of the goal tolerance within which :class:`TerrainFollower` passes a bend
waypoint even though the straight line on is shut. It must be a distance the rollouts can
land within (each step moves the robot by the setpoint times the rollout step): much
tighter, no rollout step lands within it, none counts as arriving, and standing still
beside the waypoint scores best."""
_GUARD_SAMPLES = 6
_COVARIANCE = (0.0,) * 16
_QUAD_SEGS = 4
"""Segments per quarter circle of an ORCA obstacle outline (16 for a disc)."""


class TerrainView:
    """The terrain grown by the robot's ``clearance`` (m), for rollout tests."""

    def __init__(self, terrain: TerrainMap, clearance: float) -> None:
        self.blocked = inflated_terrain(terrain, clearance)

    def inside(self, points: NDArray[np.complex128]) -> NDArray[np.bool_]:
        """Which centres (complex x + iy, any shape) would put the body in terrain."""
        out: NDArray[np.bool_] = np.asarray(
            shapely.contains_xy(self.blocked, points.real, points.imag), dtype=bool)
        return out

    def leg_open(self, start: tuple[float, float], end: tuple[float, float]) -> bool:
        """Whether the body's centre can run straight from ``start`` to ``end`` without
        coming within the clearance of terrain."""
        return not bool(shapely.intersects(self.blocked, shapely.LineString([start, end])))


class TerrainFollower(WaypointFollower):
    """The waypoint follower of a planner that sees terrain.

    A waypoint within the goal tolerance is where the path bends, and the robot may stand
    up to the tolerance off it. On a narrow path the straight line from there to the next
    waypoint can cut the grown corner of an item the leg itself clears: every rollout
    towards the next waypoint then enters terrain, standing still scores best, and the
    robot stands there. So the bend waypoint is passed only when that line is open, or
    once the robot is within ``BEND_REACH`` of the tolerance of it; until then it stays
    the target, reached (for the rollouts' arrival and terrain charge) at that tighter
    distance. Without terrain it follows the waypoints as :class:`WaypointFollower` does.
    """

    def target(self, ugv: VehicleState, view: TerrainView | None
               ) -> tuple[tuple[float, float], float] | None:
        """The waypoint to head for now and the distance (m) at which a rollout reaches it;
        None once the last one is reached."""
        robot = (ugv.x, ugv.y)
        if view is not None and self._held(robot, view):
            return self.waypoints[self.index], BEND_REACH * self.tolerance
        goal = self.goal(ugv)
        return None if goal is None else (goal, self.tolerance)

    def _held(self, robot: tuple[float, float], view: TerrainView) -> bool:
        """Within the tolerance of a bend waypoint, not yet within ``BEND_REACH`` of it,
        and the straight line on to the next waypoint shut."""
        i = self.index
        if i >= len(self.waypoints) - 1:
            return False
        off = math.dist(robot, self.waypoints[i])
        return (BEND_REACH * self.tolerance < off <= self.tolerance
                and not view.leg_open(robot, self.waypoints[i + 1]))


def terrain_cost(view: TerrainView | None, points: NDArray[np.complex128],
                 weight: NDArray[np.float64],
                 until: NDArray[np.int64] | None = None) -> NDArray[np.float64] | float:
    """Cost ``(m,)`` of rollouts ``(m, k)`` for entering terrain; 0 without terrain.

    ``until`` ``(m,)``: the step at which each rollout reaches its waypoint (``k`` if it
    does not). Its points after that step are not charged: once there the planner heads
    for the next waypoint, so a straight rollout's points past a bend of the path are not
    where the robot goes. Charging them made every rollout through a bend dearer than
    standing still short of it."""
    if view is None:
        return 0.0
    inside = view.inside(points)
    if until is not None:
        inside &= np.arange(points.shape[1])[None, :] <= until[:, None]
    hit = inside.any(axis=1)
    first = inside.argmax(axis=1)
    out: NDArray[np.float64] = np.where(
        hit, TERRAIN_PENALTY * weight[first] + np.where(first == 0, 1e6, 0.0), 0.0)
    return out


def reach_step(points: NDArray[np.complex128], goal: NDArray[np.float64],
               tolerance: float) -> NDArray[np.int64]:
    """The first step ``(m,)`` at which each rollout ``(m, k)`` is within ``tolerance`` (m)
    of its waypoint ``goal`` (where the sampling planner's arrival clock stops), ``k``
    for one that never is: :func:`terrain_cost`'s ``until``."""
    dx, dy = points.real - goal[0], points.imag - goal[1]
    reached = np.sqrt(dx * dx + dy * dy) <= tolerance
    out: NDArray[np.int64] = np.where(reached.any(axis=1), reached.argmax(axis=1),
                                      points.shape[1])
    return out


def unseen_cost(view: TerrainView, points: NDArray[np.complex128],
                weight: NDArray[np.float64], charge: float) -> NDArray[np.float64]:
    """Cost ``(m,)`` of rollouts ``(m, k)`` onto ground not seen yet: ``charge`` (s) times
    the discount weight of the first point inside, never a block (ugv_planner/sampling.py's
    ``see_unseen``)."""
    inside = view.inside(points)
    first = inside.argmax(axis=1)
    out: NDArray[np.float64] = np.where(inside.any(axis=1), charge * weight[first], 0.0)
    return out


def steer_clear(view: TerrainView, robot: tuple[float, float],
                velocity: tuple[float, float]) -> tuple[float, float]:
    """``velocity`` turned by the least angle (``GUARD_STEP`` steps, left first at a tie)
    whose straight run of ``GUARD_LOOKAHEAD`` keeps the body out of terrain; zero if every
    heading runs in. Unchanged when it already runs clear (or is zero)."""
    speed = float(np.hypot(*velocity))
    if speed == 0.0:
        return velocity
    k = np.arange(1, int(np.pi / GUARD_STEP) + 1)
    turns = np.concatenate(([0.0], np.ravel(np.column_stack((k, -k)))))[:, None] * GUARD_STEP
    # p = robot + s (cos(θ + δ), sin(θ + δ)), s in (0, lookahead]
    ahead = np.linspace(GUARD_LOOKAHEAD / _GUARD_SAMPLES, GUARD_LOOKAHEAD, _GUARD_SAMPLES)
    heading = np.exp(1j * (np.arctan2(velocity[1], velocity[0]) + turns))
    points = complex(*robot) + heading * ahead[None, :]
    free = np.flatnonzero(~view.inside(points).any(axis=1))
    if not free.size:
        return (0.0, 0.0)
    if free[0] == 0:
        return velocity
    h = complex(heading[free[0], 0])
    return (speed * h.real, speed * h.imag)


class TerrainPoints:
    """Boundary points of the terrain, every ``spacing`` (m) along each outline."""

    def __init__(self, terrain: TerrainMap, spacing: float) -> None:
        rings = []
        for item in terrain.items:
            core, radius = item_geometry(item)
            outline = shapely.get_exterior_ring(core.buffer(radius, quad_segs=16) if radius > 0
                                                else core)
            assert outline is not None  # a polygon always has an exterior ring
            n = max(3, int(np.ceil(outline.length / spacing)))
            rings.append(shapely.get_coordinates(
                shapely.line_interpolate_point(outline, np.linspace(0.0, 1.0, n,
                                                                    endpoint=False),
                                               normalized=True)))
        self.points = np.concatenate(rings) if rings else np.empty((0, 2))
        self.radius = spacing / 2.0
        self._tracks: list[Track | None] = [None] * len(self.points)
        """Each point's track, built the first time it comes inside a critical area (the
        same values every frame: a frame builds only the points it has not met yet)."""

    def tracks(self, tracks: TrackList, robot: tuple[float, float],
               critical_radius: float) -> TrackList:
        """``tracks`` with the points inside the critical area added as static obstacles."""
        d = np.hypot(self.points[:, 0] - robot[0], self.points[:, 1] - robot[1])
        near = np.flatnonzero(d <= critical_radius - self.radius)
        if not near.size:
            return tracks
        added = tuple(self._track(int(k)) for k in near)
        return dataclasses.replace(tracks, tracks=tracks.tracks + added)  # every other field kept


    def _track(self, k: int) -> Track:
        track = self._tracks[k]
        if track is None:
            x, y = float(self.points[k, 0]), float(self.points[k, 1])
            track = Track(TERRAIN_ID_BASE + k, x, y, 0.0, 0.0, _COVARIANCE, self.radius,
                          TrackStatus.CONFIRMED, measurement=(x, y))
            self._tracks[k] = track
        return track


class TerrainPolygons:
    """The terrain's outlines as RVO2 obstacles: the union of the items, each part's
    exterior ring counter-clockwise, without the closing vertex (holes are enclosed free
    pockets the robot cannot reach, left out)."""

    def __init__(self, terrain: TerrainMap) -> None:
        grow = 1.0 / np.cos(np.pi / (4 * _QUAD_SEGS))  # circumscribe the circles
        parts = []
        for item in terrain.items:
            core, radius = item_geometry(item)
            parts.append(core.buffer(radius * grow, quad_segs=_QUAD_SEGS) if radius > 0
                         else core)
        union = shapely.union_all(parts)
        polygons = list(getattr(union, "geoms", [union]))
        solid = [shapely.Polygon(shapely.get_exterior_ring(g)) for g in polygons
                 if not g.is_empty]
        self.shapes = shapely.orient_polygons(np.array(solid), exterior_cw=False)
        self.rings = [shapely.get_coordinates(shapely.get_exterior_ring(g))[:-1].tolist()
                      for g in self.shapes]

    def near(self, robot: tuple[float, float], reach: float) -> list[list[list[float]]]:
        """The outlines within ``reach`` (m) of ``robot``, in a fixed order."""
        d = shapely.distance(self.shapes, shapely.Point(robot))
        return [self.rings[k] for k in np.flatnonzero(d <= reach)]
