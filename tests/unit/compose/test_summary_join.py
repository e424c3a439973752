"""Joining sweep summaries: labelled rows in order, one key, one set of columns."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from compose.study.summary_join import join_summaries, main, parse_source
from protocol.errors import ScenarioError

HEADER = "obstacles.count,n,success,success_lo,success_hi\n"


def _summary(tmp_path: Path, name: str, body: str, header: str = HEADER) -> Path:
    path = tmp_path / f"{name}.csv"
    path.write_text(header + body)
    return path


def test_rows_keep_their_order_and_gain_the_label_first(tmp_path: Path) -> None:
    a = _summary(tmp_path, "a", "1,10,0.9,0.6,0.98\n5,10,0.5,0.2,0.8\n")
    b = _summary(tmp_path, "b", "1,20,1.0,0.8,1.0\n")
    header, rows = join_summaries([(a, "planner.name", "paper"),
                                   (b, "planner.name", "sampling")])
    assert header[0] == "planner.name"
    assert header[1:] == HEADER.strip().split(",")
    assert [(r["planner.name"], r["obstacles.count"], r["n"]) for r in rows] == [
        ("paper", "1", "10"), ("paper", "5", "10"), ("sampling", "1", "20")]


def test_two_keys_differing_columns_or_a_swept_key_are_refused(tmp_path: Path) -> None:
    a = _summary(tmp_path, "a", "1,10,0.9,0.6,0.98\n")
    other = _summary(tmp_path, "o", "1,10,0.9\n", header="obstacles.count,n,success\n")
    swept = _summary(tmp_path, "s", "paper,1,10,0.9,0.6,0.98\n",
                     header="planner.name," + HEADER)
    with pytest.raises(ScenarioError, match="different keys"):
        join_summaries([(a, "planner.name", "x"), (a, "ugv.model", "rover")])
    with pytest.raises(ScenarioError, match="columns differ"):
        join_summaries([(a, "planner.name", "x"), (other, "planner.name", "y")])
    with pytest.raises(ScenarioError, match="already a column"):
        join_summaries([(swept, "planner.name", "x")])


@pytest.mark.parametrize("text", ["a.csv", "a.csv:planner.name", ":k=v", "a.csv:=v"])
def test_a_source_without_key_and_value_is_refused(text: str) -> None:
    with pytest.raises(ScenarioError, match="SUMMARY.csv:KEY=VALUE"):
        parse_source(text)


def test_the_command_writes_the_csv_and_the_figure(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    a = _summary(tmp_path, "a", "1,10,0.9,0.6,0.98\n5,10,0.5,0.2,0.8\n")
    b = _summary(tmp_path, "b", "1,10,1.0,0.8,1.0\n5,10,0.7,0.4,0.9\n")
    out, png = tmp_path / "joined.csv", tmp_path / "joined.png"
    assert main([str(out), f"{a}:ugv.model=rover", f"{b}:ugv.model=kinematic",
                 "--figure", str(png)]) == 0
    with out.open() as f:
        assert [r["ugv.model"] for r in csv.DictReader(f)] == ["rover"] * 2 + ["kinematic"] * 2
    assert png.stat().st_size > 0
    assert main([str(out), str(tmp_path / "missing.csv") + ":k=v"]) == 2
    assert "missing.csv" in capsys.readouterr().err
