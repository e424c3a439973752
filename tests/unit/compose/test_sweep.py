"""Seeded sweeps: range parsing, the grid and its tasks, reproducible and resumable CSVs."""

from __future__ import annotations

import csv
import multiprocessing
import signal
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import pytest

from compose.run.inprocess import run_episode
from compose.study import sweep as sweep_module
from compose.study.summary import summarise
from compose.study.sweep import Grid, parse_range, run_sweep, tasks_of
from protocol.errors import ScenarioError
from protocol.scenario import Scenario, load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "compose" / "scenarios" / "paper.toml"

Progress = Callable[[Iterable[Any], int, int], Iterable[Any]]


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(PAPER)


def small_grid() -> Grid:
    return Grid((("obstacles.count", (1, 3)), ("planner.params.critical_radius", (3.0,))))


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def interrupt_after(k: int) -> Progress:
    """A progress wrapper that lets ``k`` episodes finish, then acts like Ctrl-C."""

    def progress(stream: Iterable[Any], total: int, already: int) -> Iterator[Any]:
        for i, item in enumerate(stream):
            if i == k:
                raise KeyboardInterrupt
            yield item

    return progress


# ---------------------------------------------------------------- parse_range

@pytest.mark.parametrize(("text", "expected"), [
    ("1-10", list(range(1, 11))),
    ("3-3", [3]),
    ("2,3", [2, 3]),
    (" 2, 3 ,4 ", [2, 3, 4]),
    ("0.5", [0.5]),
    ("-1", [-1]),
    ("paper,straight", ["paper", "straight"]),
    ("true,false", [True, False]),
])
def test_parse_range_values(text: str, expected: list[Any]) -> None:
    assert parse_range(text) == expected


def test_parse_range_gives_ints_for_ranges_and_floats_for_decimals() -> None:
    assert all(type(v) is int for v in parse_range("1-4"))
    assert [type(v) for v in parse_range("2,2.5")] == [int, float]


@pytest.mark.parametrize("text", ["10-1", "1.5-3"])
def test_parse_range_bad_ranges_raise(text: str) -> None:
    with pytest.raises(ScenarioError, match="range"):
        parse_range(text)


def test_parse_range_reads_float_with_negative_exponent() -> None:
    # Regression: "1e-3" contains a dash and was once taken for a range and rejected.
    assert parse_range("1e-3") == [0.001]


@pytest.mark.parametrize("text", ["", ",", " , "])
def test_parse_range_without_values_raises(text: str) -> None:
    # Regression: an empty value list once gave an empty axis, zero episodes and a crash.
    with pytest.raises(ScenarioError):
        parse_range(text)


# ---------------------------------------------------------------- grid and tasks

def test_grid_cells_are_the_product_in_cli_order() -> None:
    grid = Grid((("obstacles.count", (1, 2)), ("planner.name", ("paper", "straight"))))
    assert grid.keys == ["obstacles.count", "planner.name"]
    assert list(grid.cells()) == [
        {"obstacles.count": 1, "planner.name": "paper"},
        {"obstacles.count": 1, "planner.name": "straight"},
        {"obstacles.count": 2, "planner.name": "paper"},
        {"obstacles.count": 2, "planner.name": "straight"},
    ]


def test_tasks_trial_i_uses_seed_base_plus_i(paper: Scenario) -> None:
    base = with_overrides(paper, {"seed": 100})
    tasks = tasks_of(base, small_grid(), trials=3)
    assert [t.index for t in tasks] == list(range(6))
    assert [t.trial for t in tasks] == [0, 1, 2, 0, 1, 2]
    assert [t.seed for t in tasks] == [100, 101, 102, 100, 101, 102]
    assert [dict(t.cell)["obstacles.count"] for t in tasks] == [1, 1, 1, 3, 3, 3]


def test_empty_grid_is_one_cell(paper: Scenario) -> None:
    tasks = tasks_of(paper, Grid(()), trials=2)
    assert [(t.cell, t.seed) for t in tasks] == [((), paper.seed), ((), paper.seed + 1)]


def test_bad_key_fails_before_any_episode(paper: Scenario, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    ran: list[Scenario] = []
    monkeypatch.setattr(sweep_module, "run_episode", lambda s, record=False: ran.append(s))
    grid = Grid((("obstacles.count", (1,)), ("planner.params.critcal_radius", (3.0,))))
    with pytest.raises(ScenarioError, match=r"planner\.params\.critcal_radius.*critical_radius"):
        run_sweep(paper, grid, 2, tmp_path, workers=1)
    assert ran == []
    assert not (tmp_path / "episodes.csv").exists()


def test_bad_value_in_a_later_cell_fails_before_any_episode(
        paper: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    ran: list[Scenario] = []
    monkeypatch.setattr(sweep_module, "run_episode", lambda s, record=False: ran.append(s))
    grid = Grid((("obstacles.count", (1, 2, -1)),))
    with pytest.raises(ScenarioError, match="obstacles.count"):
        run_sweep(paper, grid, 2, tmp_path, workers=1)
    assert ran == []


# ---------------------------------------------------------------- episodes.csv

def test_csv_has_one_row_per_episode_with_its_figures(paper: Scenario, tmp_path: Path) -> None:
    rows = run_sweep(paper, small_grid(), 3, tmp_path, workers=1)
    on_disk = read_rows(tmp_path / "episodes.csv")
    assert on_disk == rows
    assert len(rows) == 2 * 3
    for column in ("seed", "trial", "obstacles.count", "planner.params.critical_radius", "outcome",
                   "time", "path_length", "min_separation"):
        assert column in rows[0]
    assert {r["outcome"] for r in rows} <= {"success", "collision", "timeout"}
    assert [(r["seed"], r["obstacles.count"]) for r in rows] == [
        (str(paper.seed + i), n) for n in ("1", "3") for i in range(3)]


def test_csv_row_matches_the_episode_run_alone(paper: Scenario, tmp_path: Path) -> None:
    rows = run_sweep(paper, small_grid(), 2, tmp_path, workers=1)
    row = rows[3]  # obstacles.count 3, trial 1
    alone = run_episode(with_overrides(paper, {"obstacles.count": 3,
                                               "planner.params.critical_radius": 3.0,
                                               "seed": paper.seed + 1}))
    assert row["outcome"] == alone.outcome
    assert float(row["time"]) == pytest.approx(alone.time, abs=1e-6)
    assert float(row["path_length"]) == pytest.approx(alone.path_length, abs=1e-6)
    assert float(row["min_separation"]) == pytest.approx(alone.min_separation, abs=1e-6)


def test_timing_csv_has_planner_time_per_frame(paper: Scenario, tmp_path: Path) -> None:
    run_sweep(paper, small_grid(), 2, tmp_path, workers=1)
    timing = read_rows(tmp_path / "timing.csv")
    assert len(timing) == 4
    assert all(float(r["planner_time_us"]) > 0 for r in timing)
    assert "planner_time_us" not in read_rows(tmp_path / "episodes.csv")[0]


def test_rerun_gives_byte_identical_csv(paper: Scenario, tmp_path: Path) -> None:
    run_sweep(paper, small_grid(), 3, tmp_path / "a", workers=1)
    run_sweep(paper, small_grid(), 3, tmp_path / "b", workers=1)
    run_sweep(paper, small_grid(), 3, tmp_path / "c", workers=2)
    first = (tmp_path / "a" / "episodes.csv").read_bytes()
    assert (tmp_path / "b" / "episodes.csv").read_bytes() == first
    assert (tmp_path / "c" / "episodes.csv").read_bytes() == first


def test_rerun_into_the_same_folder_replaces_the_rows(paper: Scenario, tmp_path: Path) -> None:
    run_sweep(paper, small_grid(), 2, tmp_path, workers=1)
    first = (tmp_path / "episodes.csv").read_bytes()
    run_sweep(paper, small_grid(), 2, tmp_path, workers=1)
    assert (tmp_path / "episodes.csv").read_bytes() == first
    assert len(read_rows(tmp_path / "timing.csv")) == 4


# ---------------------------------------------------------------- interrupt and resume

def _handlers() -> tuple[Any, Any]:
    return signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)


def test_pool_workers_leave_ctrl_c_to_the_parent_and_die_on_sigterm() -> None:
    # whatever handler the parent holds (here one that ignores SIGTERM), a forked worker
    # must not keep it: Pool.terminate() sends SIGTERM and then joins every worker
    previous = signal.signal(signal.SIGTERM, lambda *_: None)
    try:
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(1, initializer=sweep_module._worker_signals) as pool:
            got = pool.apply(_handlers)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert got == (signal.SIG_IGN, signal.SIG_DFL)


@pytest.mark.parametrize("workers", [1, 2])
def test_interrupted_sweep_keeps_rows_and_resume_completes(
        paper: Scenario, tmp_path: Path, workers: int) -> None:
    grid = Grid((("obstacles.count", (1, 2, 3)),))
    run_sweep(paper, grid, 4, tmp_path / "full", workers=1)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(paper, grid, 4, tmp_path / "cut", workers=workers,
                  progress=interrupt_after(5))
    assert len(read_rows(tmp_path / "cut" / "episodes.csv")) == 5
    calls: list[tuple[int, int]] = []

    def count(stream: Iterable[Any], total: int, already: int) -> Iterable[Any]:
        calls.append((total, already))
        return stream

    rows = run_sweep(paper, grid, 4, tmp_path / "cut", workers=workers, resume=True,
                     progress=count)
    assert calls == [(12 - 5, 5)]
    assert len(rows) == 12
    assert ((tmp_path / "cut" / "episodes.csv").read_bytes()
            == (tmp_path / "full" / "episodes.csv").read_bytes())
    assert len(read_rows(tmp_path / "cut" / "timing.csv")) == 12


def test_resume_after_truncating_to_whole_rows(paper: Scenario, tmp_path: Path) -> None:
    run_sweep(paper, small_grid(), 3, tmp_path, workers=1)
    path = tmp_path / "episodes.csv"
    full = path.read_bytes()
    lines = full.splitlines(keepends=True)
    path.write_bytes(b"".join(lines[:3]))  # header + 2 rows
    rows = run_sweep(paper, small_grid(), 3, tmp_path, workers=1, resume=True)
    assert len(rows) == 6
    assert path.read_bytes() == full


def test_resume_ignores_a_half_written_last_row(paper: Scenario, tmp_path: Path) -> None:
    # Regression: a row cut mid-line (a crash while writing) was once taken for a finished
    # episode, so the resumed file kept the broken row instead of running it again.
    run_sweep(paper, small_grid(), 3, tmp_path, workers=1)
    path = tmp_path / "episodes.csv"
    full = path.read_bytes()
    lines = full.splitlines(keepends=True)
    fields = lines[3].split(b",")  # seed, trial, count, r_ca, outcome, ...
    half = b",".join(fields[:4]) + b"," + fields[4][:3]
    path.write_bytes(b"".join(lines[:3]) + half)
    run_sweep(paper, small_grid(), 3, tmp_path, workers=1, resume=True)
    assert path.read_bytes() == full


def test_resume_without_a_file_runs_everything(paper: Scenario, tmp_path: Path) -> None:
    rows = run_sweep(paper, small_grid(), 2, tmp_path, workers=1, resume=True)
    assert len(rows) == 4
    assert len(read_rows(tmp_path / "episodes.csv")) == 4


def test_sweep_over_perception_mixes_tracker_and_ideal_rows(paper: Scenario,
                                                           tmp_path: Path) -> None:
    # Tracker rows carry tracking metrics the ideal rows have not: one header for both.
    grid = Grid((("obstacles.count", (1,)), ("sensor.perception", ("ideal", "tracker"))))
    rows = run_sweep(paper, grid, 1, tmp_path, workers=1)
    assert [r["sensor.perception"] for r in rows] == ["ideal", "tracker"]
    on_disk = read_rows(tmp_path / "episodes.csv")
    assert on_disk == rows
    ideal, tracker = on_disk
    assert ideal.keys() == tracker.keys()
    assert "gospa" in tracker
    assert ideal["gospa"] == ""
    assert float(tracker["gospa"]) >= 0


# ---------------------------------------------------------------- the paper beats straight

def test_paper_success_ratio_is_ahead_of_straight_in_every_cell(paper: Scenario,
                                                                tmp_path: Path) -> None:
    # r_ca is the paper planner's own knob (planner.params): straight takes none
    def ratios(scenario: Scenario, grid: Grid, out: Path) -> dict[tuple[str, ...], float]:
        rows = summarise(run_sweep(scenario, grid, 30, out, workers=2), grid.keys)
        return {tuple(s[k] for k in grid.keys): float(s["success"]) for s in rows}

    counts = ("obstacles.count", (2, 5, 8))
    paper_ratio = ratios(paper, Grid((counts, ("planner.params.critical_radius", (2.0, 4.0)))),
                         tmp_path / "paper")
    straight = ratios(with_overrides(paper, {"planner.name": "straight"}), Grid((counts,)),
                      tmp_path / "straight")
    assert len(paper_ratio) == 6
    for count in ("2", "5", "8"):
        for radius in ("2.0", "4.0"):
            assert paper_ratio[(count, radius)] > straight[(count,)], (paper_ratio, straight)


def test_parse_range_keeps_dashed_words_as_values() -> None:
    assert parse_range("a-b") == ["a-b"]
    assert parse_range("1e-3") == [0.001]


def test_a_key_a_cells_planner_lacks_is_blank_and_that_cell_runs_once(paper: Scenario) -> None:
    grid = Grid((("planner.name", ("paper", "sampling", "oracle")),
                 ("global_path.map", ("true", "drone")),
                 ("planner.params.critical_radius", (3.0, "auto"))))
    surveyed = with_overrides(paper, {"uav.mode": "survey", "global_path.enabled": True})
    cells = [dict(t.cell) for t in tasks_of(surveyed, grid, 1)]
    variants = [(c["planner.name"], c["global_path.map"], c["planner.params.critical_radius"])
                for c in cells]
    assert variants == [("paper", "true", 3.0), ("paper", "true", "auto"),
                        ("paper", "drone", 3.0), ("paper", "drone", "auto"),
                        ("sampling", "true", ""), ("sampling", "drone", ""),
                        ("oracle", "", "")]  # the oracle plans on the world itself


def test_a_params_key_no_planner_of_the_grid_has_is_still_refused(paper: Scenario) -> None:
    grid = Grid((("planner.name", ("paper", "sampling")),
                 ("planner.params.critcal_radius", (3.0,))))
    with pytest.raises(ScenarioError, match=r"planner\.params\.critcal_radius"):
        tasks_of(paper, grid, 1)


def test_a_trial_s_scenario_is_its_cell_s_with_its_seed(paper: Scenario) -> None:
    """Each trial's scenario is what with_overrides gives with the trial's seed, also for
    random terrain, whose start and goal are drawn from the seed when it is built (a cell
    built once with the seed swapped in kept one start and goal for every trial)."""
    import pickle

    from protocol.scenario import load_scenario

    terrain = load_scenario(ROOT / "compose" / "scenarios" / "terrain-random.toml")
    grid = Grid((("obstacles.count", (2, 3)),))
    other = with_overrides(paper, {"obstacles.max_speed": 0.5})
    for base in (paper, pickle.loads(pickle.dumps(paper)), other, paper, terrain, terrain):
        for task in tasks_of(base, grid, 3):
            want = with_overrides(base, {**dict(task.cell), "seed": task.seed})
            assert sweep_module.episode_scenario(base, task, None) == want
    starts = {sweep_module.episode_scenario(terrain, task, None).ugv.start
              for task in tasks_of(terrain, grid, 3)}
    assert len(starts) == 3  # one start per trial, shared by the cells of a trial
