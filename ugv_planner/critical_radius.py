"""r_ca from the environmental density, as the paper prescribes (Sec. IV, Fig. 5).

Fig. 5 gives the success ratio against the number of obstacles on the paper's map for
each critical radius, and the paper concludes that the radius should be chosen for the
density of the environment. A :class:`RadiusTable` is that figure as data: success per
(density, radius), where density = obstacles per free m². :func:`choose_radius`
interpolates each radius's success linearly in density (held flat beyond the table's
ends) and takes the best; a tie goes to the smaller radius, which detours less.

:func:`paper_table` is the table shipped with the package (``ugv_planner/data/
critical_radius.csv``): the Fig. 5 study's summary (docs/results/fig5/, its manifest's
sweep command) on the paper's 10 m x 10 m map, the counts over that map's
``PAPER_FREE_AREA``. It is regenerated from the study's summary with::

    python -m ugv_planner.critical_radius docs/results/fig5/fig5-summary.csv \
        > ugv_planner/data/critical_radius.csv
"""

from __future__ import annotations

import csv
import functools
import io
import math
import sys
from dataclasses import dataclass
from importlib import resources

import numpy as np
from numpy.typing import NDArray

__all__ = ["PAPER_FREE_AREA", "RadiusChoice", "RadiusTable", "choose_radius", "paper_table",
           "parse_table"]

PAPER_FREE_AREA = 100.0
"""Free area (m²) of the paper's map (compose/scenarios/paper.toml: 10 m x 10 m, no terrain)."""


@dataclass(frozen=True, slots=True)
class RadiusTable:
    """``success[i, j]``: success ratio at ``densities[i]`` (1/m², increasing) with
    critical radius ``radii[j]`` (m, increasing)."""

    densities: NDArray[np.float64]
    radii: NDArray[np.float64]
    success: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class RadiusChoice:
    """The radius chosen (m) for ``density`` (1/m²), with its interpolated success."""

    radius: float
    density: float
    success: float


def choose_radius(table: RadiusTable, density: float, fallback: float) -> RadiusChoice:
    """The best radius of ``table`` at ``density``; ``fallback`` while the density is not
    known yet (NaN: the drone has seen nothing)."""
    if not math.isfinite(density):
        return RadiusChoice(fallback, density, math.nan)
    scores = [float(np.interp(density, table.densities, table.success[:, j]))
              for j in range(table.radii.size)]
    best = int(np.argmax(scores))  # the first maximum: the smaller radius on a tie
    return RadiusChoice(float(table.radii[best]), density, scores[best])


def parse_table(text: str, free_area: float, count_key: str = "obstacles.count",
                radius_key: str = "planner.params.critical_radius") -> RadiusTable:
    """A table from a sweep summary CSV (one row per count and radius, a ``success``
    column), the counts turned into densities over ``free_area`` (m²)."""
    rows = list(csv.DictReader(io.StringIO(text)))
    if not rows:
        raise ValueError("the radius table has no rows")
    missing = {count_key, radius_key, "success"} - set(rows[0])
    if missing:
        raise ValueError(f"the radius table lacks column(s) {', '.join(sorted(missing))}")
    counts = sorted({float(r[count_key]) for r in rows})
    radii = sorted({float(r[radius_key]) for r in rows})
    success = np.full((len(counts), len(radii)), math.nan)
    for r in rows:
        success[counts.index(float(r[count_key])), radii.index(float(r[radius_key]))] = float(
            r["success"])
    if np.isnan(success).any():
        raise ValueError("the radius table is not a full grid of counts x radii")
    return RadiusTable(np.asarray(counts) / free_area, np.asarray(radii), success)


@functools.cache
def paper_table() -> RadiusTable:
    """The shipped table (module docstring), read once from the package's data."""
    text = resources.files("ugv_planner").joinpath("data/critical_radius.csv").read_text(
        encoding="utf-8")
    return parse_table(text, PAPER_FREE_AREA)


def table_csv(summary: str, radius_key: str = "planner.critical_radius") -> str:
    """The shipped table's CSV from a Fig. 5 sweep summary (whose radius column is
    ``radius_key``): its count, radius and success columns, radius renamed to the key
    r_ca has now."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["obstacles.count", "planner.params.critical_radius", "success"])
    for r in csv.DictReader(io.StringIO(summary)):
        key = radius_key if radius_key in r else "planner.params.critical_radius"
        writer.writerow([r["obstacles.count"], r[key], r["success"]])
    return out.getvalue()


if __name__ == "__main__":
    with open(sys.argv[1], encoding="utf-8") as summary_file:
        sys.stdout.write(table_csv(summary_file.read()))
