"""CPU per in-process episode of the random-terrain scenario, per planner and map.

Runs seeded episodes of ``compose/scenarios/terrain-random.toml`` at ``--obstacles`` and
``--coverage`` (default: the terrain grid's heaviest cell, n = 10 at 30 %) for each case:
``sampling-drone`` (sampling over the global path on the drone's map), ``sampling-true``
(on the true map), ``oracle``, ``paper-drone-auto`` (the paper's planner on the drone's
map, r_ca ``auto``) and ``paper-true`` (the true map, r_ca 3 m). Each episode's CPU time
(``process_time``) is taken after one untimed warm-up episode per case, and each
episode's outcome (outcome, time, ticks, path length, separation, ..., every float in
full) is hashed, so a ``--baseline`` run shows whether both codes gave the same episodes.
``--baseline REF`` runs REF's code and this checkout's side by side, alternating
(benchmarks/baseline.py), and prints the ratio; with all five cases it also prints the
terrain grid's CPU-hours at ``--grid-trials`` per cell, each of its cells costed as its
planner's case here. ``--csv`` writes the rows. Never asserted.

    python benchmarks/terrain_episode.py --seeds 3
    python benchmarks/terrain_episode.py --baseline 811a085 --rounds 2 --csv terrain.csv
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Rows, side_by_side, without, write_csv  # noqa: E402

from compose.run.inprocess import run_episode  # noqa: E402
from protocol.scenario import Scenario, load_scenario, with_overrides  # noqa: E402

SCENARIO = Path(__file__).resolve().parents[1] / "compose" / "scenarios" / "terrain-random.toml"
CASES: dict[str, dict[str, object]] = {
    "sampling-drone": {"planner.name": "sampling", "global_path.map": "drone"},
    "sampling-true": {"planner.name": "sampling", "global_path.map": "true"},
    "oracle": {"planner.name": "oracle", "global_path.map": "true"},
    "paper-drone-auto": {"planner.name": "paper", "global_path.map": "drone",
                         "planner.params.critical_radius": "auto"},
    "paper-true": {"planner.name": "paper", "global_path.map": "true",
                   "planner.params.critical_radius": 3.0},
}
GRID_CELLS = {"sampling-drone": 1, "sampling-true": 1, "oracle": 1, "paper-drone-auto": 2,
              "paper-true": 2}
"""Cells of the terrain grid per (n, coverage) each case stands for: paper's r_ca 3 m and
``auto`` on each map, sampling on each map, the oracle once (it plans on the world)."""
GRID_GROUPS = 9
"""(n, coverage) pairs of the terrain grid: n = 1, 5, 10 by 10, 20, 30 %."""


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES),
                        help="planner and map cases to time (default: all five)")
    parser.add_argument("--seeds", type=int, default=3,
                        help="seeded episodes per case, seeds 4, 5, ... (default: %(default)s)")
    parser.add_argument("--obstacles", type=int, default=10,
                        help="dynamic obstacles (default: %(default)s)")
    parser.add_argument("--coverage", type=float, default=0.3,
                        help="terrain.random.coverage (default: %(default)s)")
    parser.add_argument("--baseline", metavar="REF", default=None,
                        help="also time REF's code, side by side, and print the ratio")
    parser.add_argument("--rounds", type=int, default=1,
                        help="with --baseline: alternating runs per side (default: 1)")
    parser.add_argument("--grid-trials", type=int, default=300,
                        help="trials per cell for the grid's CPU-hours (default: %(default)s)")
    parser.add_argument("--csv", type=Path, default=None, help="write the rows to this CSV")
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def episode_digest(result: Any) -> str:
    """A hash of everything an episode row is made of, every float in full (``repr``)."""
    fields = {k: getattr(result, k) for k in type(result).__slots__
              if k not in {"planner_time", "observer_time", "recording"}}  # wall clock
    return hashlib.sha256(repr(sorted(fields.items())).encode()).hexdigest()[:16]


def case_scenario(case: str, args: argparse.Namespace) -> Scenario:
    fields = {"obstacles.count": args.obstacles, "terrain.random.coverage": args.coverage,
              **CASES[case]}
    return with_overrides(load_scenario(SCENARIO), fields)


def time_case(case: str, args: argparse.Namespace) -> dict[str, Any]:
    """Mean CPU (s) per episode of one case over its seeds, and the episodes' hash."""
    base = case_scenario(case, args)
    run_episode(with_overrides(base, {"seed": 10_000}))  # imports, compiled loops, caches
    cpu, digest = [], hashlib.sha256()
    for seed in range(4, 4 + args.seeds):
        scenario = with_overrides(base, {"seed": seed})
        start = time.process_time()
        result = run_episode(scenario)
        cpu.append(time.process_time() - start)
        digest.update(episode_digest(result).encode())
    return {"case": case, "episodes": args.seeds, "cpu_s": statistics.fmean(cpu),
            "digest": digest.hexdigest()[:16]}


def grid_hours(rows: Rows, column: str, trials: int) -> float:
    """The terrain grid's CPU-hours at ``trials`` per cell, each cell as its case."""
    by_case = {r["case"]: r[column] for r in rows}
    return GRID_GROUPS * trials * sum(by_case[c] * k for c, k in GRID_CELLS.items()) / 3600.0


def compare(args: argparse.Namespace, argv: Sequence[str]) -> Rows:
    pairs = side_by_side(Path(__file__), args.baseline, without(argv, ["--baseline",
                         "--rounds", "--csv"]), args.rounds, key=lambda r: (r["case"],))
    rows: Rows = []
    for i, first in enumerate(pairs[0][0]):
        old = min(p[0][i]["cpu_s"] for p in pairs)
        new = min(p[1][i]["cpu_s"] for p in pairs)
        same = all(p[0][i]["digest"] == p[1][i]["digest"] for p in pairs)
        rows.append({"case": first["case"], "episodes": first["episodes"],
                     "old_cpu_s": round(old, 4), "new_cpu_s": round(new, 4),
                     "speedup": round(old / new, 2), "same_episodes": same})
    if set(GRID_CELLS) <= {r["case"] for r in rows}:
        old_h = grid_hours(rows, "old_cpu_s", args.grid_trials)
        new_h = grid_hours(rows, "new_cpu_s", args.grid_trials)
        rows.append({"case": f"grid at {args.grid_trials} trials (CPU-h)", "episodes":
                     GRID_GROUPS * sum(GRID_CELLS.values()) * args.grid_trials,
                     "old_cpu_s": round(old_h, 2), "new_cpu_s": round(new_h, 2),
                     "speedup": round(old_h / new_h, 2),
                     "same_episodes": all(r["same_episodes"] for r in rows)})
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    if args.baseline is not None:
        rows = compare(args, argv)
    else:
        rows = [time_case(case, args) for case in args.cases]
    if args.json:
        print(json.dumps(rows))
        return 0
    for row in rows:
        print("  ".join(f"{k}={v}" for k, v in row.items()))
    if args.csv is not None:
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
