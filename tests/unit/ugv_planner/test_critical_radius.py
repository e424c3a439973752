"""Choosing r_ca from the density: interpolation, ties, the unknown density, bad tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ugv_planner.critical_radius import RadiusTable, choose_radius, parse_table

TABLE = RadiusTable(np.array([0.01, 0.05, 0.10]), np.array([2.0, 3.0, 4.0]),
                    np.array([[0.99, 0.99, 0.98],
                              [0.90, 0.95, 0.93],
                              [0.70, 0.80, 0.85]]))


@pytest.mark.parametrize(("density", "radius"), [
    (0.0, 2.0),     # below the table: its first row; the tie goes to the smaller radius
    (0.01, 2.0), (0.05, 3.0), (0.10, 4.0), (0.5, 4.0),
    (0.075, 4.0),   # halfway: 0.875 for r = 3 against 0.89 for r = 4
])
def test_the_best_radius_at_a_density(density: float, radius: float) -> None:
    assert choose_radius(TABLE, density, fallback=9.0).radius == radius


def test_success_is_interpolated_linearly() -> None:
    choice = choose_radius(TABLE, 0.075, fallback=9.0)
    assert choice.success == pytest.approx((0.93 + 0.85) / 2)


def test_an_unknown_density_keeps_the_fallback() -> None:
    choice = choose_radius(TABLE, math.nan, fallback=3.0)
    assert choice.radius == 3.0
    assert math.isnan(choice.success)


CSV = """obstacles.count,planner.params.critical_radius,n,success
1,2.0,10,0.99
1,3.0,10,0.98
5,2.0,10,0.80
5,3.0,10,0.90
"""


def test_a_sweep_summary_becomes_a_table_of_densities() -> None:
    table = parse_table(CSV, free_area=100.0)
    np.testing.assert_allclose(table.densities, [0.01, 0.05])
    np.testing.assert_allclose(table.radii, [2.0, 3.0])
    assert choose_radius(table, 0.05, 0.0).radius == 3.0


@pytest.mark.parametrize(("text", "message"), [
    ("", "no rows"),
    ("obstacles.count,success\n1,0.9\n", "planner.params.critical_radius"),
    (CSV.rsplit("\n", 2)[0] + "\n", "full grid"),
])
def test_bad_tables_say_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_table(text, free_area=100.0)
