"""Time each planner's ``plan`` per frame on recorded episodes.

Records ``--episodes`` seeded episodes of ``--scenario`` (default: the paper's) at
``--obstacles`` with the sampling planner, so the frames are the situations a planner
meets on the way. Then replays every frame's tracks and robot state through a fresh
instance of each planner and times each call. Prints the median and 99th percentile per
planner. ``--perception tracker`` times them on the UAV's tracks (noisy, with covariance)
instead of the scenario's own perception; several scenarios and perceptions are timed one
after the other. ``--baseline REF`` times REF's code and this checkout's side by side
(benchmarks/baseline.py) and prints the ratio; ``--csv`` writes the rows, ``--figure`` draws
them. Never asserted.

    python benchmarks/planner_time.py --obstacles 10 --episodes 20
    python benchmarks/planner_time.py --scenario compose/scenarios/paper-rover.toml \
        --perception tracker --planners sampling
    python benchmarks/planner_time.py --planners sampling --baseline dc7604e \
        --scenario compose/scenarios/paper.toml compose/scenarios/paper-rover.toml \
        --perception ideal tracker --csv planner-time.csv --figure planner-time.png
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Rows, side_by_side, without, write_csv  # noqa: E402

from compose.run.inprocess import run_episode  # noqa: E402
from protocol.scenario import load_scenario, with_overrides  # noqa: E402
from ugv_planner.registry import make_planner  # noqa: E402

PAPER = Path(__file__).resolve().parents[1] / "compose" / "scenarios" / "paper.toml"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", nargs="+", default=[str(PAPER)],
                        help="scenario files, each timed (default: paper.toml)")
    parser.add_argument("--obstacles", type=int, default=10,
                        help="obstacles per episode (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=20,
                        help="seeded episodes per planner (default: %(default)s)")
    parser.add_argument("--planners", nargs="+",
                        default=["paper", "straight", "vo", "orca", "sampling"],
                        help="planner names to time (default: the five built-in ones)")
    parser.add_argument("--perception", nargs="+", choices=("ideal", "tracker"), default=[None],
                        help="the tracks the planners see, each timed (default: the scenario's)")
    parser.add_argument("--baseline", metavar="REF", default=None,
                        help="also time REF's code, side by side, and print the ratio")
    parser.add_argument("--rounds", type=int, default=1,
                        help="with --baseline: alternating runs per side (default: 1)")
    parser.add_argument("--csv", type=Path, default=None, help="write the rows to this CSV")
    parser.add_argument("--figure", type=Path, default=None,
                        help="with --baseline: draw old and new medians per case to this PNG")
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def time_case(scenario: str, perception: str | None, args: argparse.Namespace) -> Rows:
    """Median and p99 per frame (µs) of each planner on one scenario's recorded frames."""
    fields: dict[str, object] = {"obstacles.count": args.obstacles, "planner.name": "sampling"}
    if perception is not None:
        fields["sensor.perception"] = perception
    base = with_overrides(load_scenario(scenario), fields)
    episodes = [run_episode(with_overrides(base, {"seed": s}), record=True).recording
                for s in range(args.episodes)]
    rows: Rows = []
    for name in args.planners:
        times: list[float] = []
        for s, rec in enumerate(episodes):
            assert rec is not None
            planner = make_planner(with_overrides(base, {"seed": s, "planner.name": name}))
            gc.disable()
            for truth, tracks in zip(rec.truths, rec.tracks, strict=False):
                t0 = time.perf_counter()
                planner.plan(tracks, truth.ugv, truth.tick, truth.t)
                times.append(time.perf_counter() - t0)
            gc.enable()
        us = np.array(times) * 1e6
        rows.append({"planner": name, "scenario": Path(scenario).name,
                     "perception": perception or base.sensor.perception,
                     "median_us": float(np.median(us)),
                     "p99_us": float(np.percentile(us, 99)), "frames": int(us.size)})
    return rows


def _key(row: dict[str, Any]) -> tuple[Any, ...]:
    return row["planner"], row["scenario"], row["perception"], row["frames"]


def compare(args: argparse.Namespace, argv: Sequence[str]) -> Rows:
    """Old and new side by side, case by case: the lower of each side's per-round medians,
    and the ratio."""
    common = without(argv, ("--baseline", "--rounds", "--csv", "--figure", "--scenario",
                            "--perception"))
    pairs: list[tuple[Rows, Rows]] = [([], []) for _ in range(args.rounds)]
    for scenario in args.scenario:  # one case at a time, so each pair runs close together
        for perception in args.perception:
            case = [*common, "--scenario", scenario]
            case += [] if perception is None else ["--perception", perception]
            for k, (old, new) in enumerate(side_by_side(Path(__file__), args.baseline, case,
                                                        args.rounds, _key)):
                pairs[k][0].extend(old)
                pairs[k][1].extend(new)
    rows: Rows = []
    for j, first in enumerate(pairs[0][0]):
        old = min(pair[0][j]["median_us"] for pair in pairs)
        new = min(pair[1][j]["median_us"] for pair in pairs)
        rows.append({**{k: first[k] for k in ("planner", "scenario", "perception")},
                     "baseline": args.baseline, "old_median_us": round(old, 1),
                     "new_median_us": round(new, 1), "speedup": round(old / new, 2),
                     "old_p99_us": round(min(p[0][j]["p99_us"] for p in pairs), 1),
                     "new_p99_us": round(min(p[1][j]["p99_us"] for p in pairs), 1),
                     "frames": first["frames"]})
        r = rows[-1]
        print(f"{r['planner']:>9} {r['scenario']:>16} {r['perception']:>8}: median "
              f"{old:7.1f} -> {new:7.1f} us ({r['speedup']:.2f}x), p99 {r['old_p99_us']:7.1f} "
              f"-> {r['new_p99_us']:7.1f} us ({r['frames']} frames)")
    return rows


def draw(rows: Rows, path: Path) -> None:
    """Old and new median per case side by side, the ratio over each pair."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{r['planner']}\n{Path(r['scenario']).stem}\n{r['perception']}" for r in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(rows), 3.6))
    ax.bar(x - 0.2, [r["old_median_us"] for r in rows], 0.4, label=f"old ({rows[0]['baseline']})")
    ax.bar(x + 0.2, [r["new_median_us"] for r in rows], 0.4, label="new")
    for i, r in enumerate(rows):
        ax.annotate(f"{r['speedup']:.2f}x", (i, max(r["old_median_us"], r["new_median_us"])),
                    ha="center", va="bottom", xytext=(0, 2), textcoords="offset points")
    ax.set_ylim(0.0, 1.15 * max(r["old_median_us"] for r in rows))
    ax.set_xticks(x, labels)
    ax.set_ylabel("median time per frame (µs)")
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    if args.baseline is not None:
        rows = compare(args, argv)
        if args.figure is not None:
            draw(rows, args.figure)
    else:
        rows = [r for scenario in args.scenario for perception in args.perception
                for r in time_case(scenario, perception, args)]
        if args.json:
            print(json.dumps(rows))
            return
        for r in rows:
            print(f"{r['planner']:>9}: median {r['median_us']:7.1f} us, p99 "
                  f"{r['p99_us']:7.1f} us ({r['frames']} frames, {args.obstacles} obstacles, "
                  f"{r['scenario']}, {r['perception']})")
    if args.csv is not None:
        write_csv(args.csv, rows)


if __name__ == "__main__":
    main()
