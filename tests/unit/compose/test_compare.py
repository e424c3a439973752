"""The planner comparison: success among the oracle's solvable seeds, time against
straight on the seeds both finish, one line per cell and planner."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.cli.main import main as cosim
from compose.study.compare import compare
from compose.study.compare import main as compare_main

KEYS = ["obstacles.count", "planner.name"]


def _row(seed: int, name: str, outcome: str, time: float, solvable: str = "") -> dict[str, str]:
    return {"seed": str(seed), "trial": str(seed), "obstacles.count": "5", "planner.name": name,
            "outcome": outcome, "time": str(time), "path_length": "14.0",
            "min_separation": "0.1", "ticks": "70", "solvable": solvable}


ROWS = [
    _row(1, "oracle", "success", 7.0, "1"), _row(2, "oracle", "collision", 3.0, "0"),
    _row(3, "oracle", "success", 7.0, "1"),
    _row(1, "straight", "success", 7.0), _row(2, "straight", "collision", 1.0),
    _row(3, "straight", "collision", 2.0),
    _row(1, "mine", "success", 7.7), _row(2, "mine", "collision", 2.0),
    _row(3, "mine", "success", 8.0),
]
TIMING = [{"seed": r["seed"], "obstacles.count": "5", "planner.name": r["planner.name"],
           "planner_time_us": str(10.0 * int(r["seed"]))} for r in ROWS]


def test_success_of_solvable_and_time_against_straight() -> None:
    lines = {s["planner.name"]: s for s in compare(ROWS, TIMING, KEYS)}
    mine = lines["mine"]
    assert mine["success"] == "0.6667"
    assert mine["solvable"] == "0.6667"  # seeds 1 and 3
    assert mine["success_of_solvable"] == "1.0000"  # it failed only on the unsolvable seed 2
    assert mine["time_vs_straight"] == "1.1000"  # seed 1 only: both finished, 7.7 / 7.0
    assert mine["median_planner_time_us"] == "20.0"
    assert lines["straight"]["success_of_solvable"] == "0.5000"


def test_the_drones_map_cells_take_the_oracle_of_their_own_worlds() -> None:
    """The oracle ran on the true map only (it ignores the map the planner is given):
    each drone-map cell takes the oracle of its own obstacle count, not the first one."""
    def row(n: str, m: str, name: str, seed: int, outcome: str, solvable: str = ""
            ) -> dict[str, str]:
        return {**_row(seed, name, outcome, 7.0, solvable), "obstacles.count": n,
                "global_path.map": m}

    rows = [row("1", "true", "oracle", 1, "success", "1"),
            row("1", "true", "oracle", 2, "timeout", "0"),
            row("2", "true", "oracle", 1, "success", "1"),
            row("2", "true", "oracle", 2, "success", "1"),
            *(row(n, "drone", "mine", s, "success") for n in ("1", "2") for s in (1, 2))]
    timing = [{**r, "planner_time_us": "1.0"} for r in rows]
    keys = ["obstacles.count", "global_path.map", "planner.name"]
    lines = {(s["obstacles.count"], s["planner.name"]): s for s in compare(rows, timing, keys)}
    assert lines[("1", "mine")]["solvable"] == "0.5000"
    assert lines[("2", "mine")]["solvable"] == "1.0000"


def test_sweep_over_planners_writes_the_comparison(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    paper = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"
    code = cosim(["sweep", str(paper), "--obstacles", "4", "--set",
                  "planner.name=straight,oracle,sampling", "--trials", "2", "--workers", "1",
                  "--no-progress", "--out", str(tmp_path)])
    assert code == 0
    assert (tmp_path / "compare.png").stat().st_size > 0
    table = capsys.readouterr().out
    assert "| 4 | sampling | 100.0 [" in table
    (tmp_path / "compare.csv").unlink()
    assert cosim(["compare", str(tmp_path)]) == 0  # rebuilt by the subcommand
    assert "| 4 | sampling | 100.0 [" in capsys.readouterr().out
    assert (tmp_path / "compare.csv").is_file()


def test_rebuilding_refuses_what_is_not_a_planner_sweep(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert compare_main([str(tmp_path / "missing")]) == 2
    (tmp_path / "episodes.csv").write_text("seed,trial,obstacles.count,outcome\n1,0,3,success\n")
    assert compare_main([str(tmp_path)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2
    assert "No such file" in lines[0]
    assert "planner.name was not swept" in lines[1]
    assert cosim(["compare", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("cosim compare: error: ")


def test_the_figure_draws_a_line_per_value_of_another_swept_key(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib.pyplot as plt

    from compose.study.compare import plot_compare

    def line(planner: str, n: int, latency: str, success: float) -> dict[str, str]:
        return {"planner.name": planner, "obstacles.count": str(n), "sensor.latency": latency,
                "success": str(success), "success_lo": str(success - 0.01),
                "success_hi": str(success + 0.01)}

    lines = [line("vo", n, "0.0", 0.9) for n in (1, 2)]
    lines += [line("sampling", n, lat, s) for n in (1, 2) for lat, s in (("0", 1.0), ("0.3", 0.95))]
    shown: list[list[str]] = []
    close = plt.close

    def legend_then_close(fig: plt.Figure) -> None:
        shown.append([t.get_text() for ax in fig.axes for t in ax.get_legend().get_texts()])
        close(fig)

    monkeypatch.setattr(plt, "close", legend_then_close)
    plot_compare(tmp_path / "c.png", lines, "obstacles.count", "t", ["sensor.latency"])
    assert (tmp_path / "c.png").stat().st_size > 0
    # 0 and 0.0 are one value; each (planner, latency) is its own line
    assert shown == [["vo, sensor.latency=0", "sampling, sensor.latency=0",
                      "sampling, sensor.latency=0.3"]]


def test_the_figure_has_one_title_and_success_in_percent_as_fig_5(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib.pyplot as plt

    from compose.study.compare import plot_compare

    lines = [{"planner.name": "paper", "obstacles.count": str(n), "success": "0.5",
              "success_lo": "0.4", "success_hi": "0.6"} for n in (1, 2)]
    figures: list[plt.Figure] = []
    close = plt.close
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to read it
    plot_compare(tmp_path / "c.png", lines, "obstacles.count", "paper: planners")
    (fig,) = figures
    ax = fig.axes[0]
    titles = [ax.get_title(), fig.get_suptitle()]
    assert titles.count("paper: planners") == 1
    assert list(ax.lines[0].get_ydata()) == [50.0, 50.0]
    assert "%" in ax.get_ylabel()
    assert ax.get_ylim()[1] > 100
    close(fig)
