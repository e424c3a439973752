"""Range checks of the planner params dataclasses (ugv_planner/params.py)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from ugv_planner.params import check_bounds


@dataclass
class _P:
    horizon: float = 1.0
    margin: float = 0.0
    headings: int = 8


@pytest.mark.parametrize(("field", "value", "message"), [
    ("horizon", 0.0, "horizon: must be > 0, got 0.0"),
    ("margin", -0.1, "margin: must be >= 0, got -0.1"),
    ("headings", 3, "headings: must be >= 4, got 3"),
])
def test_the_first_field_out_of_range_is_named(field: str, value: float, message: str) -> None:
    params = _P()
    setattr(params, field, value)
    with pytest.raises(ValueError, match=f"^{message}$"):
        check_bounds(params, positive=("horizon",), non_negative=("margin",),
                     at_least={"headings": 4})


def test_bounds_are_inclusive_where_they_say_so() -> None:
    check_bounds(_P(margin=0.0, headings=4), positive=("horizon",), non_negative=("margin",),
                 at_least={"headings": 4})
