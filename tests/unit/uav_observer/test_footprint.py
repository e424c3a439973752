"""Footprints: inside tests, uniform samples and the outline every renderer draws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.path import Path

from uav_observer.footprint import ConvexPolygon, Disc, Footprint, Square

FOOTPRINTS: list[Footprint] = [
    Disc(1.0, 2.0, 3.0),
    Square(1.0, 2.0, 3.0, 0.7),
    ConvexPolygon(np.array([(0.0, 0.0), (4.0, 0.0), (5.0, 3.0), (-1.0, 3.0)])),
]


@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_the_outline_bounds_what_contains_answers(footprint: Footprint) -> None:
    """A point is inside exactly when the drawn outline encloses it (away from the
    boundary, where a disc's polygon and the disc differ by the chord)."""
    outline = footprint.outline()
    assert outline.shape[1:] == (2,)
    points = np.random.default_rng(3).uniform(-5.0, 8.0, (4000, 2))
    # closed=True drops the last vertex for CLOSEPOLY: repeat the first one there
    drawn = Path(np.vstack((outline, outline[:1])), closed=True).contains_points(points)
    inside = footprint.contains(points)
    # distance to the outline's edges: points nearer than the disc's chord error are skipped
    edges = np.stack((outline, np.roll(outline, -1, axis=0)), axis=1)
    a, b = edges[:, 0], edges[:, 1]
    ab = b - a
    s = np.clip(((points[:, None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    gap = np.linalg.norm(points[:, None] - (a + s[..., None] * ab), axis=-1).min(axis=1)
    far = gap > 0.02
    assert far.sum() > 3500
    assert np.array_equal(drawn[far], inside[far])


@pytest.mark.parametrize("footprint", FOOTPRINTS)
def test_samples_are_uniform_inside(footprint: Footprint) -> None:
    points = footprint.sample(np.random.default_rng(1), 40_000)
    assert points.shape == (40_000, 2)
    assert footprint.contains(points).all()
    # uniform: a small disc well inside holds its share of the area
    centre = points.mean(axis=0)
    near = np.hypot(*(points - centre).T) <= 1.0
    assert near.mean() == pytest.approx(math.pi / footprint.area, abs=0.01)


def test_a_clockwise_polygon_is_the_same_footprint() -> None:
    corners = np.array([(0.0, 0.0), (4.0, 0.0), (5.0, 3.0), (-1.0, 3.0)])
    forward, backward = ConvexPolygon(corners), ConvexPolygon(corners[::-1])
    assert forward.area == pytest.approx(15.0) == backward.area
    points = np.array([(2.0, 1.0), (4.6, 2.9), (4.6, 0.5), (-0.9, 0.5)])
    assert forward.contains(points).tolist() == [True, True, False, False]
    assert backward.contains(points).tolist() == [True, True, False, False]


def test_the_square_outline_turns_with_yaw() -> None:
    corners = Square(0.0, 0.0, 1.0, math.pi / 4).outline()
    assert np.allclose(np.hypot(*corners.T), math.sqrt(2.0))
    # turned by 45 degrees, a corner lies on an axis
    assert np.isclose(np.abs(corners).max(axis=1), math.sqrt(2.0)).all()


@pytest.mark.parametrize("footprint", FOOTPRINTS[:2])
def test_disc_and_square_answer_as_their_formulas_bit_for_bit(footprint: Footprint) -> None:
    # the formulas as written on broadcast rows and with np.column_stack
    rng = np.random.default_rng(4)
    points = rng.uniform(-3.0, 6.0, (400, 2))
    if isinstance(footprint, Disc):
        d = points - (footprint.x, footprint.y)
        inside = (d[:, 0] ** 2 + d[:, 1] ** 2) <= footprint.radius**2
        r = footprint.radius * np.sqrt(np.random.default_rng(9).random(5))
        phi = np.random.default_rng(9).uniform(0.0, 2.0 * math.pi, 10)[5:]
        drawn = np.column_stack((footprint.x + r * np.cos(phi), footprint.y + r * np.sin(phi)))
    else:
        assert isinstance(footprint, Square)
        d = points - (footprint.x, footprint.y)
        c, s = math.cos(footprint.yaw), math.sin(footprint.yaw)
        inside = ((np.abs(d[:, 0] * c + d[:, 1] * s) <= footprint.half_side)
                  & (np.abs(-d[:, 0] * s + d[:, 1] * c) <= footprint.half_side))
        u = np.random.default_rng(9).uniform(-footprint.half_side, footprint.half_side, 10)
        drawn = np.column_stack((footprint.x + u[:5] * c - u[5:] * s,
                                 footprint.y + u[:5] * s + u[5:] * c))
    assert 0 < inside.sum() < len(points)
    assert (footprint.contains(points) == inside).all()
    assert footprint.sample(np.random.default_rng(9), 5).tobytes() == drawn.tobytes()
