"""Per-episode outcomes of one planner on an older commit's code and this checkout's.

Runs ``--episodes`` seeded episodes of each ``--scenario`` (at ``--obstacles``, with
``--perception``) once on REF's packages and once on this checkout's (benchmarks/
baseline.py), and compares each episode's outcome, ticks, path length and smallest gap.
A change meant to keep every decision matches them all exactly (tolerance 0); ``--tolerance``
allows a relative difference in the two lengths for a change that reorders floating-point
sums. Prints the success rate of each side and the episodes that differ; ``--csv`` writes one
row per case. Never asserted; exit 1 if any episode differs.

    python benchmarks/outcome_match.py --baseline bdd2bd0 --episodes 1000 \
        --scenario compose/scenarios/paper.toml compose/scenarios/paper-rover.toml
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Rows, side_by_side, without, write_csv  # noqa: E402

PAPER = Path(__file__).resolve().parents[1] / "compose" / "scenarios" / "paper.toml"
FIELDS = ("outcome", "ticks", "path_length", "min_separation")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", nargs="+", default=[str(PAPER)],
                        help="scenario files, each run (default: paper.toml)")
    parser.add_argument("--planner", default="sampling", help="(default: %(default)s)")
    parser.add_argument("--obstacles", type=int, default=10,
                        help="obstacles per episode (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=1000,
                        help="seeds 0 .. N-1 per case (default: %(default)s)")
    parser.add_argument("--perception", nargs="+", choices=("ideal", "tracker"),
                        default=["ideal", "tracker"], help="(default: both)")
    parser.add_argument("--baseline", metavar="REF", default=None,
                        help="the commit to compare with (required unless --json)")
    parser.add_argument("--tolerance", type=float, default=0.0,
                        help="relative difference allowed in path length and gap (default: 0)")
    parser.add_argument("--csv", type=Path, default=None, help="write the rows to this CSV")
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes: must be >= 1, got {args.episodes}")
    if args.baseline is None and not args.json:
        parser.error("--baseline: required (the commit to compare with)")
    return args


def run_side(args: argparse.Namespace) -> Rows:
    """One row per (scenario, perception, seed) on the code first on the path."""
    from compose.run.inprocess import run_episode
    from protocol.scenario import load_scenario, with_overrides

    rows: Rows = []
    for scenario in args.scenario:
        for perception in args.perception:
            base = with_overrides(load_scenario(scenario), {
                "obstacles.count": args.obstacles, "planner.name": args.planner,
                "sensor.perception": perception})
            for seed in range(args.episodes):
                r = run_episode(with_overrides(base, {"seed": seed}))
                rows.append({"scenario": Path(scenario).name, "perception": perception,
                             "seed": seed, "outcome": r.outcome, "ticks": r.ticks,
                             "path_length": r.path_length,
                             "min_separation": r.min_separation})
    return rows


def _same(old: dict[str, Any], new: dict[str, Any], tolerance: float) -> bool:
    if (old["outcome"], old["ticks"]) != (new["outcome"], new["ticks"]):
        return False
    return all(abs(old[k] - new[k]) <= tolerance * max(abs(old[k]), 1e-12)
               for k in ("path_length", "min_separation"))


def compare(old: Rows, new: Rows, args: argparse.Namespace) -> Rows:
    """Per case: success rate of each side and the count of differing episodes."""
    cases: dict[tuple[str, str], dict[str, Any]] = {}
    for o, n in zip(old, new, strict=True):
        case = cases.setdefault((o["scenario"], o["perception"]), {
            "scenario": o["scenario"], "perception": o["perception"],
            "planner": args.planner, "obstacles": args.obstacles, "baseline": args.baseline,
            "episodes": 0, "old_success": 0, "new_success": 0, "differing": 0,
            "tolerance": args.tolerance})
        case["episodes"] += 1
        case["old_success"] += o["outcome"] == "success"
        case["new_success"] += n["outcome"] == "success"
        if not _same(o, n, args.tolerance):
            case["differing"] += 1
            print(f"differs: {o['scenario']} {o['perception']} seed {o['seed']}: "
                  f"{[o[k] for k in FIELDS]} -> {[n[k] for k in FIELDS]}")
    rows = list(cases.values())
    for r in rows:
        r["old_success_rate"] = round(r["old_success"] / r["episodes"], 4)
        r["new_success_rate"] = round(r["new_success"] / r["episodes"], 4)
        print(f"{r['scenario']:>16} {r['perception']:>8}: success {r['old_success_rate']:.3f} "
              f"-> {r['new_success_rate']:.3f}, {r['differing']} of {r['episodes']} "
              f"episodes differ")
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    if args.json:
        print(json.dumps(run_side(args)))
        return 0
    common = without(argv, ("--baseline", "--csv", "--tolerance"))
    [(old, new)] = side_by_side(Path(__file__), args.baseline, common, 1,
                                lambda r: (r["scenario"], r["perception"], r["seed"]))
    rows = compare(old, new, args)
    if args.csv is not None:
        write_csv(args.csv, rows)
    return 1 if any(r["differing"] for r in rows) else 0


if __name__ == "__main__":
    raise SystemExit(main())
