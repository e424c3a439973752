"""protocol.terrain: the [terrain] tables load, bad geometry and blocked endpoints are named."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from protocol.errors import ExitCode, ScenarioError
from protocol.scenario import Scenario, from_dict, parse_scenario, to_dict
from protocol.terrain import free_space, terrain_items

BASE = 'waypoints = [[9.0, 9.0]]\n[ugv]\nstart = [1.0, 1.0]\n'


def _error(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(BASE + text)
    return str(info.value)


def test_a_scenario_without_terrain_has_none() -> None:
    assert Scenario().terrain.empty
    assert terrain_items(Scenario().terrain, 0, 10.0, 10.0) == ()


def test_the_three_kinds_load_and_are_named_by_key() -> None:
    s = parse_scenario(BASE + """
[[terrain.discs]]
centre = [5.0, 5.0]
radius = 1.0
[[terrain.polygons]]
points = [[2.0, 6.0], [3.0, 6.0], [3.0, 8.0]]
[[terrain.walls]]
points = [[6.0, 1.0], [6.0, 3.0], [8.0, 3.0]]
thickness = 0.3
""")
    items = terrain_items(s.terrain, s.seed, 10.0, 10.0)
    assert [i.id for i in items] == ["terrain.discs[0]", "terrain.polygons[0]", "terrain.walls[0]"]
    assert items[2].radius == pytest.approx(0.15)
    assert from_dict(to_dict(s)) == s


def test_a_self_intersecting_polygon_is_named() -> None:
    text = ("[[terrain.polygons]]\npoints = [[2.0, 2.0], [3.0, 2.0], [3.0, 3.0]]\n"
            "[[terrain.polygons]]\npoints = [[5.0, 5.0], [6.0, 6.0], [6.0, 5.0], [5.0, 6.0]]\n")
    assert _error(text) == "terrain.polygons[1].points: self-intersecting (or of zero area)"


def test_a_wall_of_no_thickness_is_named() -> None:
    text = "[[terrain.walls]]\npoints = [[5.0, 0.0], [5.0, 4.0]]\nthickness = 0.0\n"
    assert _error(text) == "terrain.walls[0].thickness: 0.0 must be > 0"


def test_a_waypoint_inside_terrain_is_named() -> None:
    text = "[[terrain.discs]]\ncentre = [9.5, 9.0]\nradius = 1.0\n"
    assert _error(text) == "waypoints[0]: (9.0, 9.0) lies inside terrain.discs[0]"


def test_a_start_too_close_to_terrain_is_named() -> None:
    # the start is 0.2 m from the disc's edge: closer than 0.25 + 0.1
    text = "[[terrain.discs]]\ncentre = [2.2, 1.0]\nradius = 1.0\n"
    message = _error(text)
    assert message.startswith("ugv.start: (1.0, 1.0) is 0.2 m from terrain.discs[0]")


def test_random_terrain_covers_its_share_and_places_endpoints_in_free_space() -> None:
    text = """
[map]
width = 20.0
height = 20.0
[terrain.random]
coverage = 0.2
place_endpoints = true
"""
    for seed in (0, 1, 2):
        s = parse_scenario(f"seed = {seed}\n" + text)
        items = terrain_items(s.terrain, seed, 20.0, 20.0)
        free = free_space(items, 20.0, 20.0, 0.0)
        assert 0.2 <= 1.0 - free.area / 400.0 < 0.3
        start, goal = s.ugv.start, s.waypoints[-1]
        assert ((start[0] - goal[0]) ** 2 + (start[1] - goal[1]) ** 2) ** 0.5 >= 8.0
        assert from_dict(to_dict(s)) == s
    other = parse_scenario("seed = 1\n" + text)
    assert parse_scenario("seed = 0\n" + text).ugv.start != other.ugv.start


def test_cosim_run_refuses_bad_terrain_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(BASE + "[[terrain.walls]]\npoints = [[5.0, 0.0], [5.0, 4.0]]\n"
                           "thickness = -1.0\n", encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "compose", "run", str(path)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == ExitCode.BAD_INPUT
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1
    assert "terrain.walls[0].thickness: -1.0 must be > 0" in lines[0]
