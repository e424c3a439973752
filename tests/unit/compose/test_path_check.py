"""compose.study.path_check: the independent shortest path the global path is judged by."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from compose.study.path_check import QUAD_SEGS, main, visibility_length
from protocol.terrain import TerrainItem, TerrainMap


def _disc_map(*items: TerrainItem) -> TerrainMap:
    return TerrainMap(0, 0.0, 0, items, 20.0, 20.0)


def test_round_one_disc_it_is_the_two_tangents_and_the_arc() -> None:
    r, c, d = 1.0, 0.4, 5.0
    terrain = _disc_map(TerrainItem("d", "disc", (10.0, 10.0), r))
    length = visibility_length(terrain, (10.0 - d, 10.0), (10.0 + d, 10.0), c)
    big = r + c
    exact = 2 * math.sqrt(d * d - big * big) + big * (math.pi - 2 * math.acos(big / d))
    # the grown disc is a polygon drawn round its circle: never shorter, and close
    assert exact - 1e-9 <= length <= exact / math.cos(math.pi / (4 * QUAD_SEGS))


def test_a_clear_line_is_the_straight_distance_and_a_walled_in_goal_is_none() -> None:
    terrain = _disc_map(TerrainItem("d", "disc", (10.0, 2.0), 0.5))
    assert visibility_length(terrain, (1.0, 10.0), (19.0, 10.0), 0.4) == 18.0
    ring = tuple(TerrainItem(f"w{k}", "disc", (10.0 + 2 * math.cos(k * math.pi / 8),
                                               10.0 + 2 * math.sin(k * math.pi / 8)), 0.6)
                 for k in range(16))
    assert visibility_length(_disc_map(*ring), (1.0, 1.0), (10.0, 10.0), 0.4) == math.inf


def test_two_items_whose_grown_discs_touch_leave_no_gap() -> None:
    """Drawn inside their circles, two grown discs that overlap by a hair would leave a
    gap between their chords, and the reference would pass where the robot cannot."""
    c = 0.4
    gap = 2 * (1.0 + c) - 0.002  # the grown discs overlap by 2 mm
    wall = tuple(TerrainItem(f"d{k}", "disc", (10.0, 1.0 + k * gap), 1.0) for k in range(8))
    length = visibility_length(_disc_map(*wall), (8.0, 8.0), (12.0, 8.0), c)
    assert length > 4.0 + 1.0  # round the wall's end, not through it


def test_main_writes_each_layouts_ratio(tmp_path: Path) -> None:
    assert main([str(tmp_path), "--layouts", "2", "--coverage", "0.2"]) == 0
    with open(tmp_path / "path-check.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["seed"] for r in rows] == ["4", "5"]
    for r in rows:
        # the grid path cannot beat the shortest path by more than the polygons' error
        assert 0.99 <= float(r["ratio"]) == pytest.approx(
            float(r["global_length"]) / float(r["shortest_length"]), abs=1e-4)
    assert (tmp_path / "path-check.png").stat().st_size > 0
    with open(tmp_path / "path-check-summary.csv") as f:
        (summary,) = csv.DictReader(f)
    assert (summary["layouts"], summary["no_path"]) == ("2", "0")
    assert float(summary["max_ratio"]) == max(float(r["ratio"]) for r in rows)
