"""The drone-map study: the drone's map after its survey, its density estimate, and
``critical_radius = "auto"`` on the paper's map (docs/results/drone-map/).

``python -m compose.study.drone_map OUT [--trials N] [--layouts N]`` writes into OUT:

- ``maps.csv``: each unstructured scenario (campus, forest, warehouse with the survey on
  and the global path on the drone's map; terrain-random as shipped, one row per seed):
  outcome, the published map's coverage and its agreement with the true cells it
  covers, the density estimate with its stated error against the true density, replans.
- ``auto.csv``: the paper scenario with ``critical_radius = "auto"`` and mapping on, per
  obstacle count n: the r_ca chosen (the share of trials per radius, read from each
  episode's last plan record), the mean density estimate against the true n / 100 m²,
  its mean absolute error and mean stated error, and the success ratio.

Every episode runs in-process (compose.run.inprocess), seeded; trial i uses seed i + 1.
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from compose.run.inprocess import run_episode
from protocol.scenario import Scenario, load_scenario, with_overrides

__all__ = ["auto_rows", "main", "map_rows"]

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
DRONE_MAP = {"uav.mode": "survey", "global_path.map": "drone"}
FIELDS = ("map_coverage", "map_agreement", "true_density", "density", "density_error",
          "replans")


def _map_row(name: str, scenario: Scenario) -> dict[str, Any]:
    r = run_episode(scenario)
    row: dict[str, Any] = {"scenario": name, "seed": scenario.seed, "outcome": r.outcome,
                           "time": round(r.time, 2)}
    row.update({k: round(r.mapping.get(k, math.nan), 5) for k in FIELDS})
    return row


def map_rows(layouts: int) -> list[dict[str, Any]]:
    """``maps.csv``'s rows (module docstring)."""
    rows = [_map_row(name, with_overrides(load_scenario(SCENARIOS / f"{name}.toml"),
                                          DRONE_MAP))
            for name in ("campus", "forest", "warehouse")]
    shipped = load_scenario(SCENARIOS / "terrain-random.toml")
    rows += [_map_row("terrain-random", with_overrides(shipped, {"seed": seed}))
             for seed in range(1, layouts + 1)]
    return rows


def auto_rows(trials: int, counts: Sequence[int] = tuple(range(1, 11))) -> list[dict[str, Any]]:
    """``auto.csv``'s rows (module docstring)."""
    paper = load_scenario(SCENARIOS / "paper.toml")
    rows = []
    for n in counts:
        radii: Counter[float] = Counter()
        estimates, stated, successes = [], [], 0
        for i in range(trials):
            r = run_episode(with_overrides(paper, {
                "seed": i + 1, "obstacles.count": n, "mapping.enabled": True,
                "planner.params.critical_radius": "auto"}), record=True)
            assert r.recording is not None
            radii[r.recording.plans[-1].critical_radius] += 1
            if math.isfinite(r.mapping["density"]):
                estimates.append(r.mapping["density"])
                stated.append(r.mapping["density_error"])
            successes += r.outcome == "success"
        true = n / 100.0
        row: dict[str, Any] = {"obstacles.count": n, "trials": trials, "true_density": true,
                               "density": round(statistics.fmean(estimates), 5),
                               "density_abs_error": round(statistics.fmean(
                                   abs(e - true) for e in estimates), 5),
                               "density_stated_error": round(statistics.fmean(stated), 5),
                               "success": round(successes / trials, 4)}
        row.update({f"share_r{radius:g}": round(radii[radius] / trials, 4)
                    for radius in (2.0, 3.0, 4.0, 5.0, 6.0)})
        rows.append(row)
    return rows


def _write(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m compose.study.drone_map",
                                description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path)
    p.add_argument("--trials", type=int, default=50, help="paper-map trials per count")
    p.add_argument("--layouts", type=int, default=5, help="terrain-random seeds")
    p.add_argument("--only", choices=["maps", "auto"],
                   help="write only maps.csv or only auto.csv (default: both)")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.only != "auto":
        _write(args.out / "maps.csv", map_rows(args.layouts))
    if args.only != "maps":
        _write(args.out / "auto.csv", auto_rows(args.trials))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
