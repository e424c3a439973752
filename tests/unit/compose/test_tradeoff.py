"""The trade-off reading of sweep summaries: averages per value, table, plot, bad keys."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from compose.cli.main import main
from compose.study.summary import summarise, write_summary
from compose.study.tradeoff import format_tradeoff, read_summary, tradeoff
from protocol.errors import ScenarioError


def _rows() -> list[dict[str, str]]:
    # two obstacle counts x two d_sz x two holding settings, 4 episodes per cell
    rows = []
    for count, d_sz, hold, outcomes, time in (
            (1, 0.25, "false", "SSSC", 7.0), (2, 0.25, "false", "SSCC", 8.0),
            (1, 0.5, "false", "SSSS", 7.5), (2, 0.5, "false", "SSSC", 8.5),
            (1, 0.25, "true", "SSCC", 7.0), (2, 0.25, "true", "SCCC", 9.0),
            (1, 0.5, "true", "SSSC", 7.2), (2, 0.5, "true", "CCCC", 0.0)):
        for o in outcomes:
            rows.append({"obstacles.count": str(count),
                         "planner.params.safe_zone_distance": str(d_sz),
                         "planner.params.hold_targets": hold,
                         "outcome": "success" if o == "S" else "collision",
                         "time": str(time), "path_length": "14.2", "min_separation": "0.6"})
    return rows


KEYS = ["obstacles.count", "planner.params.safe_zone_distance", "planner.params.hold_targets"]


def test_points_average_each_cell_equally() -> None:
    points = tradeoff(summarise(_rows(), KEYS), "planner.params.safe_zone_distance",
                      "planner.params.hold_targets")
    found = {(p.series, p.value): p for p in points}
    assert [(p.series, p.value) for p in points] == [
        ("false", "0.25"), ("false", "0.5"), ("true", "0.25"), ("true", "0.5")]
    assert found[("false", "0.25")].success == pytest.approx((0.75 + 0.5) / 2)
    assert found[("false", "0.5")].success == pytest.approx((1.0 + 0.75) / 2)
    assert found[("false", "0.5")].time == pytest.approx(8.0)
    assert found[("false", "0.5")].episodes == 8
    # a cell without a success gives no time: the mean is over the cells that have one
    assert found[("true", "0.5")].time == pytest.approx(7.2)


def test_no_success_at_all_gives_nan_time() -> None:
    rows = [r for r in _rows() if r["obstacles.count"] == "2"
            and r["planner.params.hold_targets"] == "true"
            and r["planner.params.safe_zone_distance"] == "0.5"]
    (point,) = tradeoff(summarise(rows, KEYS), "planner.params.safe_zone_distance")
    assert point.success == 0.0
    assert math.isnan(point.time)


def test_table_has_a_column_pair_per_set() -> None:
    points = tradeoff(summarise(_rows(), KEYS), "planner.params.safe_zone_distance",
                      "planner.params.hold_targets")
    table = format_tradeoff([("tuning", points), ("held-out", points[:2])],
                            "planner.params.safe_zone_distance", "planner.params.hold_targets")
    lines = table.splitlines()
    assert "success tuning (%)" in lines[0]
    assert "time held-out (s)" in lines[0]
    assert lines[2] == "| false | 0.25 | 62.5 | 7.50 | 62.5 | 7.50 |"
    assert lines[-1].endswith("|  |  |")  # not in the held-out set


def test_unknown_key_names_the_columns() -> None:
    with pytest.raises(ScenarioError, match="planner.speed: not a swept key"):
        tradeoff(summarise(_rows(), KEYS), "planner.speed")


def test_cli_prints_the_table_and_draws(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    path = tmp_path / "tune" / "summary.csv"
    path.parent.mkdir()
    write_summary(path, summarise(_rows(), KEYS))
    assert len(read_summary(path)) == 8
    png = tmp_path / "tradeoff.png"
    code = main(["tradeoff", str(path), "--vary", "planner.params.safe_zone_distance",
                 "--series", "planner.params.hold_targets", "--plot", str(png)])
    assert code == 0
    out = capsys.readouterr().out
    assert "| true | 0.5 | 37.5 | 7.20 |" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_missing_summary_is_one_line(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["tradeoff", str(tmp_path / "nope.csv"), "--vary", "x"])
    assert code == 2
    assert "no such summary file" in capsys.readouterr().err
