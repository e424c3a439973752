"""CPU per global-path search on the terrain grid's random layouts, and the path's shape.

For each layout of ``compose/scenarios/terrain-random.toml`` (seeds from ``--seed``, one
per seed and coverage, as a sweep draws them), ``ugv_planner.global_path.global_waypoints``
from the start to the goal at the planner's clearance on the true map, timed in this
process's CPU time (``process_time``, best of ``--repeat``) after one untimed search; and
the path's waypoints and length. Per coverage: the median and mean milliseconds per
search, the mean waypoints and the mean length. ``--baseline REF`` runs REF's code and
this checkout's side by side, alternating (benchmarks/baseline.py), and prints the
ratios. Never asserted.

    python benchmarks/global_path_time.py --layouts 20
    python benchmarks/global_path_time.py --layouts 20 --baseline 384da65 --csv gp.csv
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Rows, side_by_side, without, write_csv  # noqa: E402

from compose.cli.overrides import apply_overrides  # noqa: E402
from compose.run.shipped import load_named  # noqa: E402
from protocol.errors import NoGlobalPath  # noqa: E402
from ugv_planner.global_path import global_waypoints  # noqa: E402
from world_sim import World  # noqa: E402


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=4, help="the first layout's seed (default: 4)")
    p.add_argument("--layouts", type=int, default=20,
                   help="layouts per coverage (default: 20)")
    p.add_argument("--coverage", default="0.1,0.2,0.3",
                   help="terrain coverages, comma-separated (default: 0.1,0.2,0.3)")
    p.add_argument("--repeat", type=int, default=3,
                   help="timed searches per layout, the best kept (default: 3)")
    p.add_argument("--baseline", metavar="REF", default=None,
                   help="also run REF's code, side by side, and print the ratios")
    p.add_argument("--rounds", type=int, default=1,
                   help="with --baseline: alternating runs per side (default: 1)")
    p.add_argument("--csv", type=Path, default=None, help="write the rows here")
    p.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    return p.parse_args(argv)


def measure(args: argparse.Namespace) -> Rows:
    """One row per coverage (module docstring)."""
    base = load_named("terrain-random")
    rows: Rows = []
    for c in (float(v) for v in args.coverage.split(",")):
        times, waypoints, lengths, no_path = [], [], [], 0
        for seed in range(args.seed, args.seed + args.layouts):
            s = apply_overrides(base, [f"terrain.random.coverage={c}"], seed)
            terrain = World(s).terrain_map
            start, goal = s.ugv.start, s.waypoints[-1]
            search = functools.partial(global_waypoints, terrain, start, goal,
                                       s.ugv.radius + s.global_path.margin,
                                       s.global_path.resolution)
            try:
                path = search()
            except NoGlobalPath:
                no_path += 1
                continue
            best = math.inf
            for _ in range(args.repeat):
                t0 = time.process_time()
                search()
                best = min(best, time.process_time() - t0)
            times.append(1e3 * best)
            waypoints.append(len(path))
            lengths.append(sum(math.dist(a, b) for a, b in zip((start, *path), path,
                                                               strict=False)))
        rows.append({"coverage": c, "layouts": args.layouts, "no_path": no_path,
                     "median_ms": round(statistics.median(times), 2),
                     "mean_ms": round(statistics.fmean(times), 2),
                     "mean_waypoints": round(statistics.fmean(waypoints), 2),
                     "mean_length_m": round(statistics.fmean(lengths), 3)})
    return rows


def compare(args: argparse.Namespace, argv: Sequence[str]) -> Rows:
    """Each coverage's lower median and mean of the rounds, old and new."""
    common = without(argv, ("--baseline", "--rounds", "--csv"))
    pairs = side_by_side(Path(__file__), args.baseline, common, args.rounds,
                         lambda r: (r["coverage"],))
    rows: Rows = []
    for k, first in enumerate(pairs[0][1]):
        old = {f: min(p[0][k][f] for p in pairs) for f in ("median_ms", "mean_ms")}
        new = {f: min(p[1][k][f] for p in pairs) for f in ("median_ms", "mean_ms")}
        o, n = pairs[0][0][k], first
        rows.append({"coverage": first["coverage"], "layouts": first["layouts"],
                     "baseline": args.baseline, "old_median_ms": old["median_ms"],
                     "new_median_ms": new["median_ms"], "old_mean_ms": old["mean_ms"],
                     "new_mean_ms": new["mean_ms"],
                     "cost_ratio": round(new["mean_ms"] / old["mean_ms"], 2),
                     "old_mean_waypoints": o["mean_waypoints"],
                     "new_mean_waypoints": n["mean_waypoints"],
                     "old_mean_length_m": o["mean_length_m"],
                     "new_mean_length_m": n["mean_length_m"]})
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    raw = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(raw)
    rows = compare(args, raw) if args.baseline is not None else measure(args)
    if args.json:
        print(json.dumps(rows))
        return 0
    for r in rows:
        print(", ".join(f"{k} {v}" for k, v in r.items()))
    if args.csv is not None:
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
