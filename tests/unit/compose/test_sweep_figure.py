"""The sweep figure follows the sweep: its x axis, its line labels, its file name."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.cli.main import main
from compose.study.summary import summarise
from compose.study.sweep_figure import _lines, figure_name, x_axis

PAPER = str(Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml")


def cell(outcomes: str, **keys: str) -> list[dict[str, str]]:
    """Episode rows of one cell: one per letter of ``outcomes`` (s success, c collision)."""
    return [{**keys, "outcome": "success" if o == "s" else "collision", "time": "7.0",
             "path_length": "14.5", "min_separation": "0.2"} for o in outcomes]


def test_the_numeric_axis_with_most_values_is_x_even_when_obstacles_are_swept() -> None:
    keys = ["obstacles.count", "sensor.latency"]
    rows = [r for lat in ("0", "0.1", "0.2") for r in cell("ssc", **{
        "obstacles.count": "5", "sensor.latency": lat})]
    summary = summarise(rows, keys)
    assert x_axis(summary, keys) == "sensor.latency"
    assert figure_name("sensor.latency") == "success-vs-sensor-latency.png"
    assert figure_name("obstacles.count") == "fig5.png"
    fig5 = [r for n in ("1", "2", "3") for rca in ("2.0", "3.0")
            for r in cell("sc", **{"obstacles.count": n, "planner.params.critical_radius": rca})]
    assert x_axis(summarise(fig5, ["obstacles.count", "planner.params.critical_radius"]),
                  ["obstacles.count", "planner.params.critical_radius"]) == "obstacles.count"


def test_equal_results_of_unequal_settings_keep_every_value_in_the_label() -> None:
    keys = ["obstacles.count", "planner.name", "planner.params.critical_radius"]
    rows = []
    for n in ("1", "2"):
        for rca in ("2.0", "3.0"):
            rows += cell("ss", **{"obstacles.count": n, "planner.name": "paper",
                                  "planner.params.critical_radius": rca})
            rows += cell("sc", **{"obstacles.count": n, "planner.name": "straight",
                                  "planner.params.critical_radius": rca})
    lines = _lines(summarise(rows, keys), "obstacles.count",
                   ["planner.name", "planner.params.critical_radius"], [])
    labels = [label for label, _ in lines]
    assert labels == ["planner paper, r_ca 2.0/3.0 m (identical)",
                      "planner straight, r_ca 2.0/3.0 m (identical)"]
    assert [pts[0][1] for _, pts in lines] == [100.0, 50.0]  # percent, not ratio
    assert all("any" not in label for label in labels)


def test_cosim_sweep_over_latency_at_5_obstacles_draws_latency_on_x(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["sweep", PAPER, "--obstacles", "5", "--set", "sensor.latency=0,0.1,0.2",
                 "--fix", "sensor.perception=tracker", "--trials", "2", "--workers", "1",
                 "--no-progress", "--out", str(tmp_path)])
    assert code == 0
    figure = tmp_path / "success-vs-sensor-latency.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "fig5.png").exists()
    assert str(figure) in capsys.readouterr().out


def test_plot_x_must_be_a_swept_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["sweep", PAPER, "--obstacles", "5", "--trials", "1", "--plot-x",
                 "sensor.rate", "--out", str(tmp_path)])
    assert code == 2
    assert "--plot-x sensor.rate: not a swept key" in capsys.readouterr().err
    assert not (tmp_path / "episodes.csv").exists()
