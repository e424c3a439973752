"""The figure of a frame trace CSV: each interval's median per side, one bar each.

    python benchmarks/trace_figure.py docs/results/performance-7/frame-trace.csv OUT.png

Reads what ``frame_trace.py --csv`` writes (one row per side, mission and interval) and
draws, per interval, the median over each side's missions of the interval's median (µs),
the sides side by side, and the frames/s of each side's missions in the title.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from collections import defaultdict
from pathlib import Path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("csv", type=Path, help="a frame_trace.py --csv file")
    p.add_argument("out", type=Path, help="the PNG to write")
    args = p.parse_args()
    if not args.csv.is_file():
        raise SystemExit(f"{args.csv}: no such file")
    with args.csv.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{args.csv}: no rows")
    sides = list(dict.fromkeys(r["side"] for r in rows))
    intervals = list(dict.fromkeys(r["interval"] for r in rows))
    medians: dict[tuple[str, str], list[float]] = defaultdict(list)
    rates: dict[str, set[float]] = defaultdict(set)
    for r in rows:
        medians[r["side"], r["interval"]].append(float(r["median_us"]))
        if r["frames_per_s"]:
            rates[r["side"]].add(float(r["frames_per_s"]))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    height = 0.8 / len(sides)
    fig, ax = plt.subplots(figsize=(9, 0.32 * len(intervals) * len(sides) + 1.5))
    for k, side in enumerate(sides):
        values = [statistics.median(medians[side, i]) if medians[side, i] else 0.0
                  for i in intervals]
        ys = [n + k * height for n in range(len(intervals))]
        fps = ", ".join(f"{v:.0f}" for v in sorted(rates[side]))
        ax.barh(ys, values, height=height, label=f"{side} ({fps} frames/s)")
    ax.set_yticks([n + 0.4 - height / 2 for n in range(len(intervals))], intervals, fontsize=7)
    ax.invert_yaxis()
    ax.axvline(0.0, color="black", linewidth=0.5)
    ax.set_xlabel("median per frame (µs; on one CPU an interval holds what ran meanwhile)")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("Lockstep frame, 10 obstacles: where the time goes", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
