"""Time the tracker's frame at 10, 100 and 1000 obstacles in view: ``Tracker.update`` alone
and the whole ``TrackerObserver.update`` (sensor model + tracker + messages).

The obstacles circle the UAV's ground point (so they stay in the footprint), at radii
0.5-7 m and speeds 0.2-1.5 m/s; the sensor and tracker use the scenario defaults
(circle footprint of 8 m, 0.05 m noise, p_d 0.95, clutter 0.5 per frame, CV model).
``Tracker.update`` is timed on sensor frames drawn first (the same frames the observer
run draws), so only the tracker's five stages are in the figure. Prints the median and
99th percentile over the timed frames, after a warm-up that lets the tracks confirm.
``--baseline REF`` times REF's code and this checkout's side by side
(benchmarks/baseline.py) and prints the ratios; ``--csv`` writes the rows. Numbers are
for the README, never asserted.

    python benchmarks/tracker_update.py --counts 10 100 1000 --frames 300
    python benchmarks/tracker_update.py --baseline bdd2bd0 --rounds 3 --csv tracker.csv \
        --figure tracker.png
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import gc
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Rows, side_by_side, without, write_csv  # noqa: E402

from protocol.messages import ObstacleTruth, VehicleState  # noqa: E402
from protocol.scenario import Scenario, SensorConfig, TrackerConfig  # noqa: E402
from uav_observer import TrackerObserver  # noqa: E402
from uav_observer.sensor import sense  # noqa: E402
from uav_observer.sensors import make_sensor  # noqa: E402
from uav_observer.tracker import Tracker  # noqa: E402


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[10, 100, 1000],
                        help="obstacle counts in the footprint (default: 10 100 1000)")
    parser.add_argument("--frames", type=int, default=300, help="timed frames (default: 300)")
    parser.add_argument("--warmup", type=int, default=20, help="untimed frames first (default: 20)")
    parser.add_argument("--model", choices=("cv", "ca"), default="cv", help="tracker model")
    parser.add_argument("--seed", type=int, default=0, help="scenario seed (default: 0)")
    parser.add_argument("--gc", action=argparse.BooleanOptionalAction, default=True,
                        help="keep Python's garbage collector on while timing (default: on; "
                             "its gen-2 passes dominate p99 at 1000 tracks)")
    parser.add_argument("--baseline", metavar="REF", default=None,
                        help="also time REF's code, side by side, and print the ratios")
    parser.add_argument("--rounds", type=int, default=1,
                        help="with --baseline: alternating runs per side (default: 1)")
    parser.add_argument("--csv", type=Path, default=None, help="write the rows to this CSV")
    parser.add_argument("--figure", type=Path, default=None,
                        help="with --baseline: draw old and new medians to this PNG")
    parser.add_argument("--replot", type=Path, default=None, metavar="CSV",
                        help="only draw --figure from a CSV that --baseline wrote")
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def orbiting_obstacles(
    count: int, seed: int, centre: tuple[float, float]
) -> Callable[[float], tuple[ObstacleTruth, ...]]:
    """A function tick -> obstacles circling ``centre`` (m) at constant speed."""
    rng = np.random.default_rng([seed, 99])
    radius = np.sqrt(rng.uniform(0.5**2, 7.0**2, count))
    speed = rng.uniform(0.2, 1.5, count)
    phase = rng.uniform(0.0, 2.0 * math.pi, count)
    sense = rng.choice((-1.0, 1.0), count)
    omega = sense * speed / radius

    def at(t: float) -> tuple[ObstacleTruth, ...]:
        angle = phase + omega * t
        x = centre[0] + radius * np.cos(angle)
        y = centre[1] + radius * np.sin(angle)
        vx = -radius * omega * np.sin(angle)
        vy = radius * omega * np.cos(angle)
        return tuple(ObstacleTruth(i, r[0], r[1], r[2], r[3], 0.25) for i, r in enumerate(
            np.column_stack((x, y, vx, vy)).tolist()))

    return at


def _scenario(count: int, args: argparse.Namespace) -> Scenario:
    scenario = Scenario(seed=args.seed, sensor=SensorConfig(perception="tracker"),
                        tracker=TrackerConfig(model=args.model))
    return dataclasses.replace(scenario, obstacles=dataclasses.replace(
        scenario.obstacles, count=count))


def _stats(times: list[float]) -> tuple[float, float]:
    return float(np.median(times)), float(np.percentile(times, 99))


def time_tracker(count: int, args: argparse.Namespace) -> tuple[float, float, float]:
    """Median and p99 ``Tracker.update`` time (ms) and mean tracks, on pre-drawn frames."""
    scenario = _scenario(count, args)
    tracker = Tracker.from_scenario(scenario)
    uav = VehicleState(*scenario.uav.hover_point, z=-scenario.uav.altitude)
    motion = orbiting_obstacles(count, args.seed, scenario.uav.hover_point)
    rng, sensor = np.random.default_rng([scenario.seed, 1]), make_sensor(scenario.sensor)
    dt = scenario.map.dt
    frames = [(sense(motion(k * dt), uav, scenario.sensor, rng, scenario.obstacles.radius,
                     sensor)[0], k * dt) for k in range(args.warmup + args.frames)]
    state, times, kept = tracker.initial_state(), [], []
    if not args.gc:
        gc.disable()
    for k, (detections, t) in enumerate(frames):
        start = time.perf_counter()
        state = tracker.update(state, detections, t)
        elapsed = time.perf_counter() - start
        if k >= args.warmup:
            times.append(elapsed * 1e3)
            kept.append(len(state.tracks))
    gc.enable()
    return (*_stats(times), float(np.mean(kept)))


def time_observer(count: int, args: argparse.Namespace) -> tuple[float, float, float]:
    """Median and p99 ``TrackerObserver.update`` time (ms) and mean published tracks."""
    scenario = _scenario(count, args)
    observer = TrackerObserver(scenario)
    uav = VehicleState(*scenario.uav.hover_point, z=-scenario.uav.altitude)
    motion = orbiting_obstacles(count, args.seed, scenario.uav.hover_point)
    dt = scenario.map.dt
    times, published = [], []
    if not args.gc:
        gc.disable()
    for tick in range(args.warmup + args.frames):
        t = tick * dt
        obstacles = motion(t)
        start = time.perf_counter()
        tracks = observer.update(obstacles, uav, tick, t)
        elapsed = time.perf_counter() - start
        if tick >= args.warmup:
            times.append(elapsed * 1e3)
            published.append(len(tracks.tracks))
    gc.enable()
    return (*_stats(times), float(np.mean(published)))


def measure(args: argparse.Namespace) -> Rows:
    """One row per count: the tracker's and the observer's frame."""
    rows: Rows = []
    for count in args.counts:
        t_median, t_p99, tracks = time_tracker(count, args)
        o_median, o_p99, published = time_observer(count, args)
        rows.append({"obstacles": count, "tracker_median_ms": t_median, "tracker_p99_ms": t_p99,
                     "observer_median_ms": o_median, "observer_p99_ms": o_p99,
                     "tracks": tracks, "published": published})
    return rows


def compare(args: argparse.Namespace, argv: Sequence[str]) -> Rows:
    """Old and new side by side, count by count: the lower of each side's per-round
    medians (and p99s), and the ratios old / new."""
    common = without(argv, ("--baseline", "--rounds", "--csv", "--counts"))
    out: Rows = []
    for count in args.counts:  # one count at a time, so each pair runs close together
        pairs = side_by_side(Path(__file__), args.baseline, [*common, "--counts", str(count)],
                             args.rounds, lambda r: (r["obstacles"],))
        row: dict[str, Any] = {"obstacles": count, "baseline": args.baseline}
        for part in ("tracker", "observer"):
            for stat in ("median", "p99"):
                key = f"{part}_{stat}_ms"
                old = min(p[0][0][key] for p in pairs)
                new = min(p[1][0][key] for p in pairs)
                row[f"old_{key}"], row[f"new_{key}"] = round(old, 4), round(new, 4)
            row[f"{part}_speedup"] = round(row[f"old_{part}_median_ms"]
                                           / row[f"new_{part}_median_ms"], 2)
        row["tracks"] = round(pairs[0][1][0]["tracks"], 1)
        out.append(row)
        print(f"{count:>5} obstacles: tracker {row['old_tracker_median_ms']:.3f} -> "
              f"{row['new_tracker_median_ms']:.3f} ms ({row['tracker_speedup']:.2f}x), "
              f"observer {row['old_observer_median_ms']:.3f} -> "
              f"{row['new_observer_median_ms']:.3f} ms ({row['observer_speedup']:.2f}x)",
              flush=True)
    return out


def draw(rows: Rows, path: Path) -> None:
    """Old and new medians per obstacle count, the tracker's frame and the observer's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = [int(r["obstacles"]) for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for ax, part, title in zip(axes, ("tracker", "observer"),
                               ("Tracker.update", "TrackerObserver.update"), strict=True):
        at = np.arange(len(counts))
        for shift, side in ((-0.2, "old"), (0.2, "new")):
            values = [float(r[f"{side}_{part}_median_ms"]) for r in rows]
            ax.bar(at + shift, values, 0.4, label=f"{side} ({rows[0]['baseline']})"
                   if side == "old" else "new")
        for k, r in enumerate(rows):
            ax.annotate(f"{float(r[f'{part}_speedup']):.1f}x", (k, float(
                r[f"old_{part}_median_ms"])), ha="center", va="bottom", fontsize=8)
        ax.set_xticks(at, [str(c) for c in counts])
        ax.set_yscale("log")
        ax.set_xlabel("obstacles in view")
        ax.set_title(title)
    axes[0].set_ylabel("median per sensor frame (ms)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    if args.replot is not None:
        if args.figure is None:
            print("--replot: needs --figure, the PNG to draw", file=sys.stderr)
            return 2
        with args.replot.open(newline="") as f:
            draw(list(csv.DictReader(f)), args.figure)
        return 0
    if args.baseline is not None:
        rows = compare(args, argv)
        if args.figure is not None:
            draw(rows, args.figure)
    else:
        rows = measure(args)
        if args.json:
            print(json.dumps(rows))
            return 0
        print(f"model {args.model}, {args.frames} frames after {args.warmup} warm-up, "
              f"default noise, gc {'on' if args.gc else 'off'}")
        print(f"{'obstacles':>10} {'tracker ms':>11} {'p99':>8} {'observer ms':>12} {'p99':>8} "
              f"{'tracks':>7}")
        for r in rows:
            print(f"{r['obstacles']:>10d} {r['tracker_median_ms']:>11.3f} "
                  f"{r['tracker_p99_ms']:>8.3f} {r['observer_median_ms']:>12.3f} "
                  f"{r['observer_p99_ms']:>8.3f} {r['tracks']:>7.1f}")
    if args.csv is not None:
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
