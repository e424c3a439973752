"""How cost grows with the world: frames per second in-process and in lockstep, and tracker
time per frame, at 10, 100, 1,000 and 10,000 obstacles, the map grown to keep the density.

Density stays at 10 obstacles per 100 m² (the paper's 10 x 10 m with 10 obstacles), so
the map side is sqrt(10 n) m; the UGV drives its diagonal with the paper's planner. For
the tracker the drone's circular footprint covers the whole map, so every obstacle is
tracked. Each count runs seeded in-process episodes until ``--frames`` frames are timed
(or ``--budget`` seconds pass), each episode cut to at most ``--episode-frames`` frames
(the time limit is shortened; a big map would otherwise take thousands of frames); a
frame's time excludes building the world (sampled obstacle trajectories), which is
reported per episode beside it. Lockstep runs the same scenario (ideal perception) as
real processes over Zenoh (``compose.run.launcher.up``) and takes world_sim's own frames/s;
it gets fewer frames as the world grows (``--lockstep-work`` obstacle-frames, at least 20
frames). The exponent b of time per frame ~ n^b is a least-squares fit on log axes.

    python benchmarks/scaling.py --plot docs/results/scaling.png --csv docs/results/scaling.csv
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from compose.run.inprocess import run_episode
from compose.run.launcher import up
from protocol.scenario import Scenario, load_scenario, with_overrides
from world_sim import World

PAPER = Path(__file__).resolve().parent.parent / "compose" / "scenarios" / "paper.toml"
LINE = re.compile(r"frames=(\d+) frames_per_s=([\d.]+)")
SERIES = {"inprocess_ideal_ms": "in-process frame, ideal perception",
          "inprocess_tracker_ms": "in-process frame, tracker",
          "tracker_ms": "tracker update (observer)",
          "lockstep_ms": "lockstep frame (processes, ideal)"}


def grown(n: int, perception: str, seed: int, frames: int) -> Scenario:
    """The paper scenario with ``n`` obstacles on a map grown to keep its density, its
    time limit cut to ``frames`` frames."""
    side = math.sqrt(10.0 * n)
    dt = load_scenario(PAPER).map.dt
    return with_overrides(load_scenario(PAPER), {
        "seed": seed, "obstacles.count": n, "map.width": side, "map.height": side,
        "waypoints": [[side, side]], "uav.hover_point": [side / 2, side / 2],
        "sensor.perception": perception, "sensor.sensing_radius": side / math.sqrt(2) + 1.0,
        "map.timeout_per_metre": frames * dt / (side * math.sqrt(2)),
        "timing.lockstep_timeout": 120.0})


@dataclass
class Row:
    n: int
    side: float
    setup_ms: float = math.nan
    inprocess_ideal_ms: float = math.nan
    inprocess_tracker_ms: float = math.nan
    tracker_ms: float = math.nan
    lockstep_ms: float = math.nan
    frames_ideal: int = 0
    frames_tracker: int = 0
    frames_lockstep: int = 0
    load: float = 0.0


def measure(n: int, perception: str, frames: int, episode_frames: int, budget: float
            ) -> tuple[float, float, float, int]:
    """(s per frame, observer s per frame, world set-up s per episode, frames timed)."""
    done = seed = 0
    wall = observe = setup = 0.0
    start = time.perf_counter()
    while done < frames and (not done or time.perf_counter() - start < budget):
        seed += 1
        scenario = grown(n, perception, seed, episode_frames)
        t0 = time.perf_counter()
        World(scenario)
        t1 = time.perf_counter()
        result = run_episode(scenario)
        t2 = time.perf_counter()
        setup += t1 - t0
        wall += max(0.0, (t2 - t1) - (t1 - t0))
        observe += result.observer_time * result.ticks
        done += result.ticks
    return wall / done, observe / done, setup / seed, done


def lockstep(n: int, frames: int, missions: int = 5) -> tuple[float, int]:
    """(s per frame, frames) of lockstep missions as processes: seeds 1, 2, ... until
    ``frames`` frames ran (an episode may end early) or ``missions`` missions."""
    seconds = 0.0
    done = 0
    for seed in range(1, missions + 1):
        scenario = grown(n, "ideal", seed, frames)
        with tempfile.TemporaryDirectory() as logs:
            result = up(scenario, f"scaling-{n}-{seed}", log_dir=logs, status=None,
                        start_timeout=600.0)
            text = (Path(logs) / "world_sim.log").read_text()
        match = LINE.search(text)
        if match is None:
            raise SystemExit(f"no latency line in world_sim's log ({result.outcome}):\n{text}")
        got = int(match.group(1))
        seconds += got / float(match.group(2))
        done += got
        if done >= frames:
            break
    return seconds / done, done


def exponent(counts: list[int], seconds: list[float]) -> float:
    """b of seconds ~ a n^b (least squares on log-log)."""
    return float(np.polyfit(np.log(counts), np.log(seconds), 1)[0])


def fits(rows: list[Row]) -> dict[str, float]:
    out = {}
    for key in SERIES:
        kept = [(r.n, getattr(r, key)) for r in rows if math.isfinite(getattr(r, key))]
        if len(kept) >= 2:
            out[key] = exponent([k[0] for k in kept], [k[1] for k in kept])
    return out


def plot(path: str, rows: list[Row], slopes: dict[str, float]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    counts = [r.n for r in rows]
    for key, label in SERIES.items():
        kept = [(r.n, getattr(r, key)) for r in rows if math.isfinite(getattr(r, key))]
        if kept:
            ax.loglog([k[0] for k in kept], [k[1] for k in kept], "o-",
                      label=f"{label}: n^{slopes.get(key, math.nan):.2f}")
    first = rows[0].inprocess_ideal_ms
    ax.loglog(counts, [first * c / counts[0] for c in counts], "k:",
              label="linear, from the first in-process point")
    ax.set(xlabel="obstacles n (map grown to keep 10 per 100 m²)", ylabel="ms per frame",
           title="Cost per frame as the world grows (fitted exponents)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"plot written to {path}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--counts", type=int, nargs="+", default=[10, 100, 1000, 10000],
                   help="obstacle counts (default: 10 100 1000 10000)")
    p.add_argument("--frames", type=int, default=300,
                   help="timed in-process frames per count (default: %(default)s)")
    p.add_argument("--episode-frames", type=int, default=150,
                   help="frames an episode lasts at most (default: %(default)s)")
    p.add_argument("--budget", type=float, default=120.0,
                   help="seconds per count and perception at most, after the first "
                        "episode (default: %(default)s)")
    p.add_argument("--lockstep-work", type=int, default=200_000,
                   help="lockstep frames per count: this over n, at most 300 and at "
                        "least 20 (default: %(default)s; 0 skips lockstep)")
    p.add_argument("--plot", help="write the log-log figure here (PNG)")
    p.add_argument("--csv", help="write the table here")
    args = p.parse_args()
    rows = []
    print(f"{os.cpu_count()} cores; times are ms per frame")
    print("| obstacles | map (m) | world set-up (ms) | in-process ideal | in-process tracker "
          "| tracker update | lockstep (processes) | lockstep frames/s | frames timed "
          "(ideal, tracker, lockstep) | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in args.counts:
        row = Row(n, math.sqrt(10 * n))
        ideal, _, row.setup_ms, row.frames_ideal = measure(
            n, "ideal", args.frames, args.episode_frames, args.budget)
        tracked, tracker, _, row.frames_tracker = measure(
            n, "tracker", args.frames, args.episode_frames, args.budget)
        row.inprocess_ideal_ms, row.inprocess_tracker_ms = 1e3 * ideal, 1e3 * tracked
        row.tracker_ms, row.setup_ms = 1e3 * tracker, 1e3 * row.setup_ms
        if args.lockstep_work > 0:
            frames = min(300, max(20, args.lockstep_work // n))
            seconds, row.frames_lockstep = lockstep(n, frames)
            row.lockstep_ms = 1e3 * seconds
        row.load = os.getloadavg()[0]
        rows.append(row)
        print(f"| {n:,} | {row.side:.0f} | {row.setup_ms:.1f} | {row.inprocess_ideal_ms:.3f} "
              f"| {row.inprocess_tracker_ms:.3f} | {row.tracker_ms:.3f} | "
              f"{row.lockstep_ms:.3f} | {1e3 / row.lockstep_ms:,.1f} | {row.frames_ideal}, "
              f"{row.frames_tracker}, {row.frames_lockstep} | {row.load:.2f} |", flush=True)
    slopes = fits(rows)
    for key, b in slopes.items():
        flag = "  (worse than linear)" if b > 1.1 else ""
        print(f"{SERIES[key]}: time per frame ~ n^{b:.2f}{flag}")
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow([*Row.__dataclass_fields__])
            writer.writerows([[getattr(r, k) for k in Row.__dataclass_fields__] for r in rows])
        print(f"table written to {args.csv}")
    if args.plot:
        plot(args.plot, rows, slopes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
