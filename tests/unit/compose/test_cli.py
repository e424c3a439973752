"""The ``cosim`` command line: help, ``run`` exit codes and errors, ``sweep`` outputs."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

from compose.cli.main import main

ROOT = Path(__file__).resolve().parents[3]
PAPER = str(ROOT / "compose" / "scenarios" / "paper.toml")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXIT = {"success": 0, "collision": 3, "timeout": 4}


def exit_code(argv: list[str]) -> int:
    """``main(argv)``'s status, whether it returns or argparse raises SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def outcome_of(text: str) -> str:
    match = re.search(r"outcome=(\w+)", text)
    assert match, text
    return match.group(1)


# ---------------------------------------------------------------- help

def test_top_level_help_lists_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code(["--help"]) == 0
    out = capsys.readouterr().out
    for word in ("run", "sweep", "up", "record", "replay", "--log-level"):
        assert word in out


@pytest.mark.parametrize(("command", "flags"), [
    ("run", ["--inprocess", "--seed", "--set", "--plot", "--tracks"]),
    ("sweep", ["--obstacles", "--critical-radius", "--set", "--fix", "--trials", "--seed",
               "--workers", "--out", "--resume", "--progress"]),
    ("up", []),
    ("record", []),
    ("replay", []),
])
def test_subcommand_help_mentions_its_flags(command: str, flags: list[str],
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: cosim {command}")
    for flag in flags:
        assert flag in out


def test_no_subcommand_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code([]) == 2
    assert "COMMAND" in capsys.readouterr().err


# ---------------------------------------------------------------- run

def test_run_prints_outcome_and_exits_with_its_code(capsys: pytest.CaptureFixture[str]) -> None:
    code = exit_code(["run", PAPER, "--inprocess"])
    out = capsys.readouterr().out
    assert code == EXIT[outcome_of(out)]
    for word in ("time=", "path_length=", "min_separation="):
        assert word in out


@pytest.mark.parametrize(("extra", "outcome"), [
    (["--set", "obstacles.count=0"], "success"),
    (["--set", "obstacles.count=0", "--set", "planner.speed=0.01"], "timeout"),
    (["--seed", "1", "--set", "obstacles.count=8", "--set", "planner.name=straight"],
     "collision"),
])
def test_run_exit_code_per_outcome(extra: list[str], outcome: str,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    code = exit_code(["run", PAPER, "--inprocess", *extra])
    assert outcome_of(capsys.readouterr().out) == outcome
    assert code == EXIT[outcome]


def test_run_bad_set_key_exits_2_with_a_hint(capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code(["run", PAPER, "--inprocess", "--set",
                      "planner.params.critcal_radius=4"]) == 2
    err = capsys.readouterr().err
    assert "planner.params.critcal_radius" in err
    assert "did you mean 'critical_radius'" in err


def test_run_bad_set_syntax_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code(["run", PAPER, "--inprocess", "--set", "obstacles.count"]) == 2
    assert "key=value" in capsys.readouterr().err


def test_run_missing_scenario_exits_2_naming_the_file(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    missing = tmp_path / "nowhere.toml"
    assert exit_code(["run", str(missing), "--inprocess"]) == 2
    captured = capsys.readouterr()
    assert str(missing) in captured.err
    assert "not found" in captured.err
    assert "outcome=" not in captured.out


def test_run_plot_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.png"
    code = exit_code(["run", PAPER, "--inprocess", "--plot", str(out)])
    assert code == EXIT[outcome_of(capsys.readouterr().out)]
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    assert out.stat().st_size > 10_000


# ---------------------------------------------------------------- sweep

def sweep(out: Path, *extra: str) -> int:
    return exit_code(["sweep", PAPER, "--trials", "2", "--obstacles", "1-2", "--workers", "1",
                      "--no-progress", "--out", str(out), *extra])


def test_sweep_writes_csvs_plot_and_prints_the_table(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    out = tmp_path / "results"
    assert sweep(out) == 0
    printed = capsys.readouterr().out
    with (out / "episodes.csv").open(newline="") as f:
        episodes = list(csv.DictReader(f))
    with (out / "summary.csv").open(newline="") as f:
        summary = list(csv.DictReader(f))
    assert [(r["obstacles.count"], r["seed"]) for r in episodes] == [
        ("1", "1"), ("1", "2"), ("2", "1"), ("2", "2")]
    assert [(s["obstacles.count"], s["n"]) for s in summary] == [("1", "2"), ("2", "2")]
    assert (out / "fig5.png").read_bytes()[:8] == PNG_SIGNATURE
    assert (out / "timing.csv").exists()
    table = [line for line in printed.splitlines() if line.startswith("|")]
    assert len(table) == 2 + 2
    assert "obstacles.count" in table[0]


def test_sweep_seed_flag_moves_the_base_seed(tmp_path: Path) -> None:
    assert sweep(tmp_path, "--seed", "50") == 0
    with (tmp_path / "episodes.csv").open(newline="") as f:
        assert {r["seed"] for r in csv.DictReader(f)} == {"50", "51"}


def test_sweep_bad_set_key_exits_2_before_any_episode(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    assert sweep(tmp_path, "--set", "planner.nmae=paper,straight") == 2
    assert "planner.nmae" in capsys.readouterr().err
    assert not (tmp_path / "episodes.csv").exists()


def test_sweep_trials_below_one_exits_2(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code(["sweep", PAPER, "--trials", "0", "--out", str(tmp_path)]) == 2
    assert "--trials" in capsys.readouterr().err


def test_sweep_resume_completes_to_the_same_file(tmp_path: Path) -> None:
    assert sweep(tmp_path / "full") == 0
    assert sweep(tmp_path / "part") == 0
    episodes = tmp_path / "part" / "episodes.csv"
    full = episodes.read_bytes()
    episodes.write_bytes(b"".join(full.splitlines(keepends=True)[:2]))
    assert sweep(tmp_path / "part", "--resume") == 0
    assert episodes.read_bytes() == (tmp_path / "full" / "episodes.csv").read_bytes()


def test_sweep_over_planner_name_only(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    # Regression: without --obstacles the first key (planner.name) is the Fig. 5 x axis;
    # plot_fig5 once raised ValueError on float("paper") after the CSVs were written.
    code = exit_code(["sweep", PAPER, "--trials", "2", "--workers", "1", "--no-progress",
                      "--set", "planner.name=paper,straight", "--out", str(tmp_path)])
    assert code == 0
    assert (tmp_path / "summary.csv").exists()
    assert "straight" in capsys.readouterr().out


def test_sweep_non_numeric_critical_radius_exits_2(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    # Regression: cmd_sweep.grid_of's float() on each value once let ValueError escape as
    # a traceback instead of a one-line error with exit status 2.
    assert sweep(tmp_path, "--critical-radius", "abc") == 2
    assert "critical" in capsys.readouterr().err


def test_sweep_empty_value_list_exits_2(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    # Regression: "--set planner.name=" once gave an empty axis, zero episodes, and an
    # IndexError in write_summary on the empty summary.
    assert sweep(tmp_path, "--set", "planner.name=") == 2
    assert "planner.name" in capsys.readouterr().err
