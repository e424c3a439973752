"""What a sensor sees on the ground plane: a footprint answers "is this point inside",
draws clutter uniformly over itself and gives its own outline for the renderers.

A footprint is any object with the four members of :class:`Footprint`; the built-in ones
are the :class:`Disc` (``sensor.footprint = "circle"``), the :class:`Square` (the nadir
``camera``) and the :class:`ConvexPolygon`, from which a new sensor can build its
footprint without writing the geometry again (docs/extending/sensors.md). Points are in
the map frame (x north, y east, m); every method is vectorised over points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = ["OUTLINE_POINTS", "ConvexPolygon", "Disc", "Footprint", "Square"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

OUTLINE_POINTS = 72
"""Vertices of a disc's drawn outline (5 degrees apart)."""


class Footprint(Protocol):
    """The ground area one sensor frame covers."""

    @property
    def area(self) -> float:
        """Area (m²); 0 means the frame sees nothing (and draws no clutter)."""
        ...

    def contains(self, points: FloatArray) -> BoolArray:
        """Which of ``points`` (shape (n, 2), m) lie inside (boundary included)."""
        ...

    def sample(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``n`` points uniform over the footprint, shape (n, 2) (m)."""
        ...

    def outline(self) -> FloatArray:
        """The boundary as a closed polygon's vertices, shape (m, 2) (m, map frame), in
        order; every renderer draws this and nothing else."""
        ...


def _as_points(points: FloatArray) -> FloatArray:
    return np.asarray(points, dtype=np.float64).reshape(-1, 2)


def _columns(x: FloatArray, y: FloatArray) -> FloatArray:
    """``np.column_stack((x, y))`` for two (n,) float arrays, without its generality (a
    frame's clutter is a point or two, where that overhead was most of the cost)."""
    out = np.empty((len(x), 2))
    out[:, 0], out[:, 1] = x, y
    return out


@dataclass(frozen=True, slots=True)
class Disc:
    """A disc of ``radius`` (m) around (``x``, ``y``) (m)."""

    x: float
    y: float
    radius: float

    @property
    def area(self) -> float:
        return math.pi * self.radius**2

    def contains(self, points: FloatArray) -> BoolArray:
        p = _as_points(points)
        # per column against the scalar centre: the same differences as a broadcast row
        dx, dy = p[:, 0] - self.x, p[:, 1] - self.y
        inside: BoolArray = (dx**2 + dy**2) <= self.radius**2
        return inside

    def sample(self, rng: np.random.Generator, n: int) -> FloatArray:
        if n == 0:
            return np.empty((0, 2))
        # r = R sqrt(u) makes the density uniform over the disc's area
        r = self.radius * np.sqrt(rng.random(n))
        phi = rng.uniform(0.0, 2.0 * math.pi, n)
        return _columns(self.x + r * np.cos(phi), self.y + r * np.sin(phi))

    def outline(self) -> FloatArray:
        a = np.linspace(0.0, 2.0 * math.pi, OUTLINE_POINTS, endpoint=False)
        return np.column_stack((self.x + self.radius * np.cos(a),
                                self.y + self.radius * np.sin(a)))


@dataclass(frozen=True, slots=True)
class Square:
    """A square of half-side ``half_side`` (m) centred on (``x``, ``y``), its sides along
    and across ``yaw`` (rad): a nadir camera's square image on the ground."""

    x: float
    y: float
    half_side: float
    yaw: float = 0.0

    @property
    def area(self) -> float:
        return (2.0 * self.half_side) ** 2

    def contains(self, points: FloatArray) -> BoolArray:
        d = _as_points(points) - (self.x, self.y)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        # along = c dx + s dy, across = -s dx + c dy (body axes of the UAV)
        along = d[:, 0] * c + d[:, 1] * s
        across = -d[:, 0] * s + d[:, 1] * c
        inside: BoolArray = (np.abs(along) <= self.half_side) & (np.abs(across)
                                                                 <= self.half_side)
        return inside

    def sample(self, rng: np.random.Generator, n: int) -> FloatArray:
        if n == 0:
            return np.empty((0, 2))
        along = rng.uniform(-self.half_side, self.half_side, n)
        across = rng.uniform(-self.half_side, self.half_side, n)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return _columns(self.x + along * c - across * s, self.y + along * s + across * c)

    def outline(self) -> FloatArray:
        corners = np.array([(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)]) * self.half_side
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        # body (along, across) -> map: x = c u - s v, y = s u + c v
        placed: FloatArray = corners @ np.array([[c, s], [-s, c]]) + (self.x, self.y)
        return placed


@dataclass(frozen=True, slots=True, eq=False)
class ConvexPolygon:
    """Any convex footprint, from its ``vertices`` (shape (m, 2), m, map frame, in order,
    either turn): a rectangular image, a forward-looking trapezoid, a sector."""

    vertices: FloatArray

    def __post_init__(self) -> None:
        v = _as_points(self.vertices)
        # shoelace: a clockwise polygon has negative signed area; keep them anticlockwise
        if _signed_area(v) < 0:
            v = v[::-1]
        object.__setattr__(self, "vertices", v)

    @property
    def area(self) -> float:
        return abs(_signed_area(self.vertices))

    def contains(self, points: FloatArray) -> BoolArray:
        p = _as_points(points)
        v = self.vertices
        inside = np.ones(p.shape[0], dtype=bool)
        for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
            # inside an anticlockwise polygon: left of (or on) every edge a -> b
            cross = (b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0])
            inside &= cross >= -1e-12
        return inside

    def sample(self, rng: np.random.Generator, n: int) -> FloatArray:
        if n == 0 or len(self.vertices) < 3:
            return np.empty((0, 2))
        v = self.vertices
        a, b, c = v[0], v[1:-1], v[2:]
        # a fan of triangles from vertex 0, each picked by its share of the area
        weights = np.abs((b[:, 0] - a[0]) * (c[:, 1] - a[1]) - (b[:, 1] - a[1]) * (c[:, 0] - a[0]))
        which = np.searchsorted(np.cumsum(weights) / weights.sum(), rng.random(n), side="right")
        which = np.minimum(which, len(weights) - 1)
        u, w = rng.random(n), rng.random(n)
        # fold (u, w) with u + w > 1 back into the triangle: uniform over it
        fold = u + w > 1.0
        u, w = np.where(fold, 1.0 - u, u), np.where(fold, 1.0 - w, w)
        points: FloatArray = a + u[:, None] * (b[which] - a) + w[:, None] * (c[which] - a)
        return points

    def outline(self) -> FloatArray:
        return self.vertices.copy()


def _signed_area(v: FloatArray) -> float:
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
