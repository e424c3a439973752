"""Sweeps run planner by planner, merged, compare as one sweep over planners would."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from compose.cli.main import main as cosim
from compose.study.compare import main as compare_main

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"


def _sweep(out: Path, *args: str) -> None:
    code = cosim(["sweep", str(PAPER), "--obstacles", "3,6", "--trials", "3", "--workers", "1",
                  "--no-progress", "--out", str(out), *args])
    assert code == 0


def _success(folder: Path) -> dict[tuple[str, str], str]:
    with (folder / "compare.csv").open(newline="") as f:
        return {(r["obstacles.count"], r["planner.name"]): r["success"] + r["time_vs_straight"]
                for r in csv.DictReader(f)}


def test_merged_sweeps_compare_as_one_sweep(tmp_path: Path) -> None:
    _sweep(tmp_path / "paper", "--fix", "planner.name=paper")
    _sweep(tmp_path / "straight", "--fix", "planner.name=straight")
    _sweep(tmp_path / "both", "--set", "planner.name=paper,straight")
    merged = tmp_path / "merged"
    assert compare_main([str(merged), "--from", str(tmp_path / "paper"),
                         str(tmp_path / "straight")]) == 0
    assert _success(merged) == _success(tmp_path / "both")
    with (merged / "episodes.csv").open(newline="") as f:
        header = next(csv.reader(f))
    assert header[:5] == ["seed", "trial", "obstacles.count", "sensor.perception",
                          "planner.name"]


def test_other_worlds_are_refused_and_leave_no_folder(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    _sweep(tmp_path / "a", "--fix", "planner.name=paper")
    _sweep(tmp_path / "b", "--fix", "planner.name=straight", "--fix", "ugv.radius=0.3")
    merged = tmp_path / "merged"
    assert compare_main([str(merged), "--from", str(tmp_path / "a"), str(tmp_path / "b")]) == 2
    assert not merged.exists()
    assert "differ in ugv.radius (0.25 vs 0.3)" in capsys.readouterr().err


def test_a_random_layout_is_not_the_corner_to_corner_mission(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]
                                                             ) -> None:
    _sweep(tmp_path / "a", "--fix", "planner.name=paper")
    _sweep(tmp_path / "b", "--fix", "planner.name=straight", "--random-layout", "8")
    assert compare_main([str(tmp_path / "m"), "--from", str(tmp_path / "a"),
                         str(tmp_path / "b")]) == 2
    assert "differ in --random-layout (None vs 8.0)" in capsys.readouterr().err


TERRAIN = PAPER.parent / "terrain-random.toml"


def test_sweeps_on_the_true_and_the_drones_map_merge_with_the_map_a_column(
        tmp_path: Path) -> None:
    for m in ("true", "drone"):
        assert cosim(["sweep", str(TERRAIN), "--obstacles", "1", "--trials", "2",
                      "--workers", "1", "--no-progress", "--out", str(tmp_path / m),
                      "--fix", f'global_path.map="{m}"']) == 0
    merged = tmp_path / "merged"
    assert compare_main([str(merged), "--from", str(tmp_path / "true"),
                         str(tmp_path / "drone")]) == 0
    with (merged / "episodes.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["seed"], r["global_path.map"]) for r in rows] == [
        ("4", "true"), ("5", "true"), ("4", "drone"), ("5", "drone")]
