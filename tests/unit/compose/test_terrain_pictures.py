"""Terrain in pictures and sweep rows: the items drawn, the global path's waypoints drawn,
an occupancy grid drawn where its geometry says, and terrain collisions counted apart."""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.patches import PathPatch

from compose.record.plot import episode_figure
from compose.record.terrain_layer import (
    draw_occupancy,
    draw_terrain,
    planned_waypoints,
    scenario_terrain,
)
from compose.run.inprocess import run_episode
from compose.study.sweep import Grid, run_sweep
from protocol.scenario import Scenario, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[3]
FOREST = ROOT / "compose" / "scenarios" / "forest.toml"

WALL = """
name = "wall"
seed = 1
waypoints = [[10.0, 5.0]]

[map]
width = 12.0
height = 10.0

[ugv]
start = [2.0, 5.0]

[obstacles]
count = 0

[planner]
name = "straight"

[[terrain.walls]]
points = [[6.0, 3.0], [6.0, 7.0]]
thickness = 0.4
"""


@pytest.fixture
def ax() -> Iterator[Axes]:
    fig, axes = plt.subplots()
    yield axes
    plt.close(fig)


def _terrain_patches(axes: Axes) -> list[PathPatch]:
    return [p for p in axes.patches if isinstance(p, PathPatch)]


def test_every_item_is_drawn_where_it_is(ax: Axes) -> None:
    terrain = scenario_terrain(parse_scenario(WALL))
    draw_terrain(ax, terrain)
    (patch,) = _terrain_patches(ax)
    inside = patch.get_path().contains_points([(6.0, 5.0), (6.15, 3.0), (7.0, 5.0)])
    assert inside.tolist() == [True, True, False]  # on the wall, in its cap, beside it


def test_episode_picture_shows_terrain_and_the_global_path(tmp_path: Path) -> None:
    scenario = load_scenario(FOREST)
    terrain = scenario_terrain(scenario)
    planned = planned_waypoints(scenario, terrain)
    assert len(planned) > len(scenario.waypoints)  # it bends around the trunks
    result = run_episode(scenario, record=True)
    assert result.recording is not None
    fig = episode_figure(scenario, result.recording.truths, result.recording.events)
    axes = fig.axes[0]
    assert len(_terrain_patches(axes)) == len(terrain.items)
    lines = {str(line.get_label()): line for line in axes.get_lines()}
    path = np.asarray(lines["global path"].get_xydata())
    assert path[1:].tolist() == [list(p) for p in planned]
    plt.close(fig)


def test_occupancy_grid_lands_on_its_cells(ax: Axes) -> None:
    grid = np.zeros((4, 6))
    grid[1, 2] = 1.0  # row 1 (y), column 2 (x)
    draw_occupancy(ax, grid, origin=(1.0, 2.0), resolution=0.5)
    (image,) = ax.get_images()
    assert image.get_extent() == [1.0, 4.0, 2.0, 4.0]
    rgba = np.asarray(image.get_array())
    assert rgba[1, 2, 3] > 0  # the occupied cell shows
    assert rgba[0, 0, 3] == 0  # a free one does not


def test_sweep_rows_count_terrain_collisions_apart(tmp_path: Path) -> None:
    base: Scenario = parse_scenario(WALL)
    run_sweep(base, Grid((("planner.name", ("straight", "vo")),)), 1, tmp_path, workers=1)
    with (tmp_path / "episodes.csv").open() as f:
        rows = {r["planner.name"]: r for r in csv.DictReader(f)}
    assert rows["straight"]["outcome"] == "collision"
    assert rows["straight"]["terrain_collision"] == "1"
    assert rows["vo"]["terrain_collision"] == "0"


def test_foxglove_map_carries_terrain_outlines_and_the_planned_route() -> None:
    from compose.record.foxglove_channels import FoxgloveConverter
    from world_sim import World

    scenario = load_scenario(FOREST)
    converter = FoxgloveConverter(scenario=scenario)
    assert converter.convert(World(scenario).truth)
    assert converter.static is not None
    outlines, route = converter.static
    terrain = scenario_terrain(scenario)
    assert len(outlines) == len(terrain.items)
    assert route == [scenario.ugv.start, *planned_waypoints(scenario, terrain)]


def test_compare_counts_terrain_collisions_per_planner() -> None:
    from compose.study.compare import compare

    def row(seed: int, planner: str, outcome: str, terrain: int) -> dict[str, str]:
        return {"seed": str(seed), "planner.name": planner, "outcome": outcome, "time": "5.0",
                "path_length": "9.0", "min_separation": "1.0",
                "terrain_collision": str(terrain)}

    rows = [row(1, "paper", "collision", 1), row(2, "paper", "collision", 0),
            row(1, "sampling", "success", 0), row(2, "sampling", "success", 0)]
    lines = {line["planner.name"]: line for line in compare(rows, [], ["planner.name"])}
    assert lines["paper"]["terrain_collisions"] == "1"
    assert lines["sampling"]["terrain_collisions"] == "0"
