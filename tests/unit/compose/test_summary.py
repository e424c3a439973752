"""Sweep summaries: Wilson intervals, per-cell counts and ratios, the table and Fig. 5."""

from __future__ import annotations

import csv
import struct
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from compose.study.stats import wilson_interval
from compose.study.summary import format_table, plot_fig5, summarise, write_summary

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
Z2 = 1.959963984540054 ** 2


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def row(count: int, r_ca: float, outcome: str, time: float = 7.5, length: float = 14.0,
        sep: float = 0.1) -> dict[str, str]:
    return {"seed": "1", "obstacles.count": str(count), "planner.params.critical_radius": str(r_ca),
            "outcome": outcome, "time": str(time), "path_length": str(length),
            "min_separation": str(sep)}


KEYS = ["obstacles.count", "planner.params.critical_radius"]


# ---------------------------------------------------------------- Wilson interval

@given(n=st.integers(1, 5000), data=st.data())
def test_wilson_interval_lies_within_unit_range(n: int, data: st.DataObject) -> None:
    k = data.draw(st.integers(0, n))
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= hi <= 1.0


@given(n=st.integers(1, 5000), data=st.data())
def test_wilson_interval_contains_the_ratio(n: int, data: st.DataObject) -> None:
    k = data.draw(st.integers(0, n))
    lo, hi = wilson_interval(k, n)
    # BUG (rounding): at k = 0 and k = n the bound can miss p by one ulp, e.g.
    # wilson_interval(10, 10)[1] == 0.9999999999999999 and wilson_interval(0, 3)[0] > 0.
    assert lo <= k / n <= hi


@given(n=st.integers(1, 5000), data=st.data())
def test_wilson_interval_is_symmetric_under_swapping_outcomes(n: int, data: st.DataObject
                                                              ) -> None:
    k = data.draw(st.integers(0, n))
    lo, hi = wilson_interval(k, n)
    lo2, hi2 = wilson_interval(n - k, n)
    assert lo == pytest.approx(1 - hi2, abs=1e-12)
    assert hi == pytest.approx(1 - lo2, abs=1e-12)


@given(n=st.integers(1, 2000))
def test_wilson_interval_narrows_with_more_trials(n: int) -> None:
    lo1, hi1 = wilson_interval(n // 2, n)
    lo4, hi4 = wilson_interval(4 * (n // 2), 4 * n)
    assert hi4 - lo4 < hi1 - lo1


@pytest.mark.parametrize("n", [1, 10, 40, 200])
def test_wilson_interval_known_values_at_the_ends(n: int) -> None:
    assert wilson_interval(0, n) == pytest.approx((0.0, Z2 / (n + Z2)), abs=1e-12)
    assert wilson_interval(n, n) == pytest.approx((n / (n + Z2), 1.0), abs=1e-12)


def test_wilson_interval_known_value_8_of_10() -> None:
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)


def test_wilson_interval_of_no_trials_is_uninformative() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)


# ---------------------------------------------------------------- summarise

def sample_rows() -> list[dict[str, str]]:
    return [row(1, 3.0, "success", time=7.0, length=14.0),
            row(1, 3.0, "success", time=8.0, length=15.0),
            row(1, 3.0, "success", time=9.0, length=16.0),
            row(1, 3.0, "collision", time=2.0, length=3.0, sep=-0.1),
            row(2, 3.0, "timeout", time=42.0, length=1.0),
            row(2, 3.0, "collision", time=1.0, length=2.0, sep=-0.2)]


def test_summarise_counts_and_ratios_per_cell() -> None:
    summary = summarise(sample_rows(), KEYS)
    assert [(s["obstacles.count"], s["n"]) for s in summary] == [("1", "4"), ("2", "2")]
    first, second = summary
    assert (first["success"], first["collision"], first["timeout"]) == (
        "0.7500", "0.2500", "0.0000")
    assert (second["success"], second["collision"], second["timeout"]) == (
        "0.0000", "0.5000", "0.5000")
    lo, hi = wilson_interval(3, 4)
    assert (first["success_lo"], first["success_hi"]) == (f"{lo:.4f}", f"{hi:.4f}")


def test_summarise_means_use_successes_for_time_and_length() -> None:
    first, second = summarise(sample_rows(), KEYS)
    assert first["mean_time_success"] == "8.0000"
    assert first["mean_path_length_success"] == "15.0000"
    assert first["mean_min_separation"] == "0.0500"
    assert second["mean_time_success"] == ""  # no success in the cell


def test_summarise_ratios_add_up_to_one() -> None:
    for s in summarise(sample_rows(), KEYS):
        total = float(s["success"]) + float(s["collision"]) + float(s["timeout"])
        assert total == pytest.approx(1.0, abs=1e-3)


def test_write_summary_round_trips(tmp_path: Path) -> None:
    summary = summarise(sample_rows(), KEYS)
    write_summary(tmp_path / "summary.csv", summary)
    with (tmp_path / "summary.csv").open(newline="") as f:
        assert list(csv.DictReader(f)) == summary


# ---------------------------------------------------------------- table and plot

def test_format_table_has_a_header_a_rule_and_one_line_per_cell() -> None:
    lines = format_table(summarise(sample_rows(), KEYS), KEYS).splitlines()
    assert len(lines) == 2 + 2
    assert lines[0].startswith("| obstacles.count | planner.params.critical_radius | n |")
    assert lines[1] == "|" + "---|" * 6
    lo, hi = wilson_interval(3, 4)
    assert lines[2] == f"| 1 | 3.0 | 4 | 0.750 [{lo:.3f}, {hi:.3f}] | 0.250 | 0.000 |"
    assert lines[3].endswith("| 0.500 | 0.500 |")


def test_plot_fig5_writes_a_png(tmp_path: Path) -> None:
    rows = [row(n, r, "success" if (n + i) % 3 else "collision")
            for n in (1, 2, 3) for r in (2.0, 3.0) for i in range(5)]
    out = plot_fig5(tmp_path / "fig5.png", summarise(rows, KEYS), KEYS)
    assert out == tmp_path / "fig5.png"
    assert png_size(out) == (960, 600)  # figsize (8, 5) at 120 dpi
    assert out.stat().st_size > 10_000


def test_plot_fig5_with_a_non_numeric_axis_only(tmp_path: Path) -> None:
    # Regression: with planner.name as the only swept key it is the x axis, where
    # float("paper") once raised ValueError.
    rows = [{**row(1, 3.0, o), "planner.name": name}
            for name, o in (("paper", "success"), ("straight", "collision"))]
    out = plot_fig5(tmp_path / "fig5.png", summarise(rows, ["planner.name"]), ["planner.name"])
    assert png_size(out)[0] > 0
