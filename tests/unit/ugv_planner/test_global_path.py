"""ugv_planner.global_path: near-shortest collision-free waypoints, a clear "no path"."""

from __future__ import annotations

import dataclasses
import itertools
import math

import networkx as nx
import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point

from protocol.terrain import TerrainItem, TerrainMap, item_geometry
from ugv_planner.global_path import (
    GAP_GAIN,
    NoGlobalPath,
    crosses_inflated,
    global_waypoints,
    inflated_terrain,
)

CLEARANCE = 0.4
SIZE = 12.0


def random_map(seed: int) -> TerrainMap:
    rng = np.random.default_rng(seed)
    items = []
    for k in range(8):
        c = rng.uniform(2.0, 10.0, 2)
        if k % 2:
            items.append(TerrainItem(f"d{k}", "disc", (float(c[0]), float(c[1])),
                                     float(rng.uniform(0.3, 1.0))))
        else:
            h = float(rng.uniform(0.3, 1.0))
            items.append(TerrainItem(f"p{k}", "polygon", (c[0] - h, c[1] - h, c[0] + h,
                                                          c[1] - h, c[0], c[1] + h)))
    return TerrainMap(0, 0.0, 0, tuple(items), SIZE, SIZE)


def visibility_length(terrain: TerrainMap, start: tuple[float, float],
                      goal: tuple[float, float]) -> float:
    """Shortest path over the inflated obstacles' vertices (networkx), independently."""
    grown = [item_geometry(i)[0].buffer(item_geometry(i)[1] + CLEARANCE, quad_segs=4)
             for i in terrain.items]
    union = shapely.union_all(grown)
    # vertices pushed out a hair so that edges along a boundary do not count as crossing
    nodes = [start, goal]
    for poly in getattr(union, "geoms", [union]):
        ring = poly.exterior
        for x, y in ring.coords[:-1]:
            p = Point(x, y)
            if 0 <= x <= SIZE and 0 <= y <= SIZE and union.distance(p) == 0:
                nodes.append((x, y))
    shrunk = union.buffer(-1e-6)
    shapely.prepare(shrunk)
    g = nx.Graph()
    for a, b in itertools.combinations(range(len(nodes)), 2):
        if not shrunk.intersects(LineString([nodes[a], nodes[b]])):
            g.add_edge(a, b, weight=math.dist(nodes[a], nodes[b]))
    return float(nx.shortest_path_length(g, 0, 1, weight="weight"))


def path_length(start: tuple[float, float], waypoints: tuple[tuple[float, float], ...]) -> float:
    points = (start, *waypoints)
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


@pytest.mark.parametrize("seed", range(6))
def test_the_path_is_free_and_within_ten_percent_of_the_shortest(seed: int) -> None:
    terrain = random_map(seed)
    start, goal = (0.5, 0.5), (11.5, 11.5)
    waypoints = global_waypoints(terrain, start, goal, CLEARANCE, 0.1)
    assert waypoints[-1] == goal
    cores = [item_geometry(i) for i in terrain.items]
    for a, b in itertools.pairwise((start, *waypoints)):
        line = LineString([a, b])
        assert min(c.distance(line) - r for c, r in cores) >= CLEARANCE
    shortest = visibility_length(terrain, start, goal)
    assert path_length(start, waypoints) <= 1.10 * shortest
    assert path_length(start, waypoints) >= shortest - 1e-3


def test_a_clear_line_is_one_waypoint() -> None:
    terrain = TerrainMap(0, 0.0, 0, (TerrainItem("d", "disc", (6.0, 2.0), 0.5),), SIZE, SIZE)
    assert global_waypoints(terrain, (1.0, 6.0), (11.0, 6.0), CLEARANCE, 0.1) == ((11.0, 6.0),)


def test_a_walled_in_goal_is_no_global_path() -> None:
    ring = TerrainItem("w", "wall", (8.0, 8.0, 11.0, 8.0, 11.0, 11.0, 8.0, 11.0, 8.0, 8.0), 0.1)
    terrain = TerrainMap(0, 0.0, 0, (ring,), SIZE, SIZE)
    with pytest.raises(NoGlobalPath, match="no global path from"):
        global_waypoints(terrain, (1.0, 1.0), (9.5, 9.5), CLEARANCE, 0.1)


def split_wall(gap: float, at: float = 6.0) -> TerrainMap:
    """A wall across the map at x = 6 with one opening whose grown caps leave ``gap`` (m)
    at x = 6, its middle at ``at``: between cell centres (0.1 m grid) for the default."""
    grown = 0.1 + CLEARANCE  # the wall's half thickness and the clearance
    low, high = at - 0.5 * gap - grown, at + 0.5 * gap + grown
    return TerrainMap(0, 0.0, 0, (TerrainItem("a", "wall", (6.0, 0.0, 6.0, low), 0.1),
                                  TerrainItem("b", "wall", (6.0, high, 6.0, SIZE), 0.1)),
                      SIZE, SIZE)


def clearance_of(terrain: TerrainMap, start: tuple[float, float],
                 waypoints: tuple[tuple[float, float], ...]) -> float:
    cores = [item_geometry(i) for i in terrain.items]
    return min(c.distance(LineString([a, b])) - r
               for a, b in itertools.pairwise((start, *waypoints)) for c, r in cores)


@pytest.mark.parametrize("at", [5.98, 6.0, 6.03])
def test_a_gap_narrower_than_a_cell_between_items_stays_open(at: float) -> None:
    """No cell centre lies in a 3 cm opening: a grid of centres alone finds no path."""
    terrain = split_wall(0.03, at)
    start, goal = (2.0, 10.0), (10.0, 10.0)
    waypoints = global_waypoints(terrain, start, goal, CLEARANCE, 0.1)
    assert waypoints[-1] == goal
    assert clearance_of(terrain, start, waypoints) >= CLEARANCE
    crossings = [a[1] + (6.0 - a[0]) * (b[1] - a[1]) / (b[0] - a[0])
                 for a, b in itertools.pairwise((start, *waypoints)) if a[0] < 6.0 <= b[0]]
    assert len(crossings) == 1
    assert abs(crossings[0] - at) <= 0.015


def test_an_opening_just_shut_is_no_global_path() -> None:
    """The loose cells reach into an opening the grown caps close by 1 cm; no point of it
    is free, so the search must not take it."""
    with pytest.raises(NoGlobalPath, match="no global path from"):
        global_waypoints(split_wall(-0.01), (2.0, 2.0), (10.0, 10.0), CLEARANCE, 0.1)


def test_a_strip_narrower_than_half_a_cell_along_the_border_stays_open() -> None:
    """The wall's grown end leaves 3 cm to the map's lower border, where the lowest cell
    centres (5 cm up) are inside it; the centre may pass there, as the world allows."""
    reach = 0.1 + CLEARANCE
    terrain = TerrainMap(0, 0.0, 0, (TerrainItem("w", "wall", (6.0, 0.03 + reach, 6.0, SIZE),
                                                 0.1),), SIZE, SIZE)
    start, goal = (2.0, 2.0), (10.0, 2.0)
    waypoints = global_waypoints(terrain, start, goal, CLEARANCE, 0.1)
    assert waypoints[-1] == goal
    assert clearance_of(terrain, start, waypoints) >= CLEARANCE
    assert all(0.0 <= x <= SIZE and 0.0 <= y <= SIZE for x, y in waypoints)
    assert min(y for x, y in waypoints) < 0.03


def split_wall_with_a_way_round(gap: float) -> TerrainMap:
    """:func:`split_wall`'s opening at y = 6, and the wall's upper part ending 1 m short
    of the top: a way round through free cell centres too."""
    base = split_wall(gap)
    a, b = base.items
    top = TerrainItem("b", "wall", (6.0, b.points[1], 6.0, SIZE - 1.0), 0.1)
    return dataclasses.replace(base, items=(a, top))


@pytest.mark.parametrize(("radius", "x"), [(0.5, 6.0), (1.0, 6.03), (2.0, 6.07)])
def test_a_path_round_an_item_bends_where_there_is_room(radius: float, x: float) -> None:
    """The gap-keeping path is no shorter here than the one through free cell centres
    (within GAP_GAIN), so the latter is taken: its bends keep room beyond the clearance
    instead of lying on its edge in a row of short legs round the curve."""
    terrain = TerrainMap(0, 0.0, 0, (TerrainItem("d", "disc", (x, 6.0), radius),), SIZE, SIZE)
    start = (1.0, 6.1)
    waypoints = global_waypoints(terrain, start, (11.0, 6.0), CLEARANCE, 0.1)
    centre, r = item_geometry(terrain.items[0])
    rooms = [centre.distance(Point(p)) - r - CLEARANCE for p in waypoints[:-1]]
    assert rooms
    assert min(rooms) >= 0.04
    assert len(waypoints) <= 4


def test_the_gap_keeping_path_is_taken_when_much_shorter() -> None:
    """Through a 3 cm opening (no centre in it) against round the wall's end, far longer."""
    terrain = split_wall_with_a_way_round(0.03)
    start, goal = (2.0, 6.0), (10.0, 6.0)
    waypoints = global_waypoints(terrain, start, goal, CLEARANCE, 0.1)
    assert path_length(start, waypoints) < (1.0 - GAP_GAIN) * 2.0 * math.dist(start, (6.0, 11.0))
    assert clearance_of(terrain, start, waypoints) >= CLEARANCE
    assert max(y for _, y in waypoints) < 7.0


@pytest.mark.parametrize("seed", range(4))
def test_a_line_crosses_the_grown_items_as_it_crosses_their_union(seed: int) -> None:
    """crosses_inflated tests the items one by one, never building the union, and agrees
    with the union on lines that miss, graze and cross them (grazing ones included:
    tangent to a grown disc from outside and from a hair inside)."""
    terrain = random_map(seed)
    rng = np.random.default_rng(100 + seed)
    union = inflated_terrain(terrain, CLEARANCE)
    lines = [LineString(rng.uniform(0.0, SIZE, (2, 2))) for _ in range(150)]
    for item in terrain.items:
        core, radius = item_geometry(item)
        if item.kind == "disc":
            c, reach = core.centroid, radius + CLEARANCE
            lines += [LineString([(c.x - 3.0, c.y + reach + d), (c.x + 3.0, c.y + reach + d)])
                      for d in (-1e-4, 2e-3)]
    answers = [crosses_inflated(terrain, CLEARANCE, line) for line in lines]
    assert answers == [union.intersects(line) for line in lines]
    assert 0 < sum(answers) < len(answers)
