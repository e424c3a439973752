"""The numpy inside test and the chunked bisection give shapely's answers, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.scenario import parse_scenario
from protocol.terrain import TerrainItem, terrain_items
from world_sim import terrain_loops
from world_sim.bounce import TerrainBounce
from world_sim.terrain import BISECT_STEPS, StaticTerrain
from world_sim.trajectory import Segment

SCENARIO = """
[map]
width = 20.0
height = 20.0
[obstacles]
count = 4
[terrain.random]
coverage = 0.3
[[terrain.walls]]
points = [[3.0, 6.0], [9.0, 6.0], [9.0, 12.0]]
thickness = 0.2
[[terrain.polygons]]
points = [[12.0, 2.0], [17.0, 3.0], [14.0, 7.0]]
"""


def terrain(seed: int) -> StaticTerrain:
    s = parse_scenario(f"seed = {seed}\n" + SCENARIO)
    return StaticTerrain(terrain_items(s.terrain, s.seed, 20.0, 20.0), 20.0, 20.0)


def boundary_points(t: StaticTerrain, clearance: float, rng: np.random.Generator) -> np.ndarray:
    """Centres on the inflated boundary of every item, nudged by a few ulps either way."""
    out = []
    for core, r in zip(t.cores, t.radii, strict=True):
        ring = core.buffer(r + clearance, quad_segs=8).exterior.coords
        xy = np.asarray(ring, dtype=np.float64)
        out.append(xy + rng.normal(0.0, 1e-15, xy.shape))
        out.append(xy + rng.normal(0.0, 1e-9, xy.shape))
    return np.concatenate(out)


@pytest.fixture(params=[True, False], ids=["compiled", "arrays"])
def loops(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> bool:
    """Both forms: the compiled loop (where numba is installed) and the array form."""
    if request.param and not terrain_loops.compiled():
        pytest.skip("numba is not installed")
    monkeypatch.setattr(terrain_loops, "compiled", lambda: bool(request.param))
    return bool(request.param)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("clearance", [0.0, 0.3, 1.0])
def test_inside_is_gaps_at_or_below_zero(seed: int, clearance: float, loops: bool) -> None:
    t = terrain(seed)
    rng = np.random.default_rng(seed)
    points = np.concatenate([rng.uniform(-1.0, 21.0, (2000, 2)),
                             boundary_points(t, clearance, rng)])
    expected = t.gaps(points, clearance) <= 0.0
    assert expected.any()
    assert not expected.all()
    np.testing.assert_array_equal(t.inside(points, clearance), expected)
    for p, e in zip(points[::97], expected[::97], strict=True):  # one centre at a time
        assert bool(t.inside(p[None, :], clearance)[0]) == bool(e)


def test_inside_a_polygon_far_from_its_edges_is_inside(loops: bool) -> None:
    square = TerrainItem("big", "polygon", (2.0, 2.0, 18.0, 2.0, 18.0, 18.0, 2.0, 18.0))
    t = StaticTerrain((square,), 20.0, 20.0)
    points = np.array([[10.0, 10.0], [1.0, 10.0], [2.0 - 0.25, 10.0]])
    np.testing.assert_array_equal(t.inside(points, 0.3), [True, False, True])
    np.testing.assert_array_equal(t.inside(points, 0.3), t.gaps(points, 0.3) <= 0.0)


def sequential_contact(bounce: TerrainBounce, seg: Segment, lo: float, hi: float) -> float:
    """The bisection one midpoint at a time, on shapely's gap."""
    for _ in range(BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        tau = mid - seg.t0
        p = seg.p0 + tau * (seg.v0 + 0.5 * tau * seg.a)
        if bounce.terrain.gaps(p[None, :], bounce.radius)[0] <= 0.0:
            hi = mid
        else:
            lo = mid
    return lo


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_contact_bisection_is_the_sequential_one(seed: int, loops: bool) -> None:
    bounce = TerrainBounce(parse_scenario(f"seed = {seed}\n" + SCENARIO))
    rng = np.random.default_rng(seed)
    found = 0
    for _ in range(200):
        p0 = rng.uniform(1.0, 19.0, 2)
        v0, a = rng.uniform(-1.5, 1.5, 2), rng.uniform(-1.0, 1.0, 2)
        seg = Segment(0.0, 3.0, p0, v0, a, v0 + 3.0 * a)
        if not bounce.is_free(p0):
            continue
        times = np.linspace(0.0, 3.0, 301)[1:]
        tau = times[:, None]
        gaps = bounce.terrain.gaps(p0 + tau * (v0 + 0.5 * tau * a), bounce.radius)
        hits = np.flatnonzero(gaps <= 0.0)
        if not hits.size:
            assert bounce._first_contact(seg) is None
            continue
        k = int(hits[0])
        lo = 0.0 if k == 0 else float(times[k - 1])
        assert bounce._first_contact(seg) == sequential_contact(bounce, seg, lo, float(times[k]))
        found += 1
    assert found > 20
