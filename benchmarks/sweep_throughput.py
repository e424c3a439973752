"""Sweep throughput on the Fig. 5 grid with ideal perception: episodes/s and frames/s per core.

Runs ``--trials`` episodes per cell of the paper's grid (obstacles 1-10 x r_ca 2-6) with
one worker and with ``--workers``, and projects the time of the full 1000-trial grid
(50,000 episodes). ``--profile`` adds a cProfile of one worker's share, by cumulative time.

    python benchmarks/sweep_throughput.py --trials 20
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import platform
import pstats
import sys
import time
from pathlib import Path

from compose.study.sweep import Grid, SweepTask, episode_row, execute, tasks_of
from protocol.scenario import Scenario, load_scenario

SCENARIO = Path(__file__).resolve().parent.parent / "compose" / "scenarios" / "paper.toml"
GRID = Grid((("obstacles.count", tuple(range(1, 11))),
             ("planner.params.critical_radius", (2.0, 3.0, 4.0, 5.0, 6.0))))
FULL_EPISODES = 50_000


def measure(base: Scenario, tasks: list[SweepTask], workers: int) -> tuple[float, int]:
    """Wall seconds and total frames for ``tasks`` on ``workers`` processes."""
    start = time.perf_counter()
    rows = execute((base, None), tasks, (workers, "local", None), None, 0)
    frames = sum(int(row["ticks"]) for _, row in rows)
    return time.perf_counter() - start, frames


def profile(base: Scenario, tasks: list[SweepTask], top: int) -> str:
    prof = cProfile.Profile()
    prof.enable()
    for task in tasks:
        episode_row((base, task, None))
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20, help="episodes per cell (default: 20)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: all cores, %(default)s)")
    p.add_argument("--profile", action="store_true", help="print a cProfile of one worker")
    args = p.parse_args()
    base = load_scenario(SCENARIO)
    tasks = tasks_of(base, GRID, args.trials)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}; {len(tasks)} episodes "
          f"({args.trials} per cell x {len(tasks) // args.trials} cells), ideal perception")
    print("| workers | episodes/s | frames/s | frames/s per core | projected 50,000 episodes |")
    print("|---|---|---|---|---|")
    for workers in sorted({1, args.workers}):
        wall, frames = measure(base, tasks, workers)
        eps = len(tasks) / wall
        print(f"| {workers} | {eps:.1f} | {frames / wall:,.0f} | {frames / wall / workers:,.0f} "
              f"| {FULL_EPISODES / eps / 60:.1f} min |", flush=True)
    if args.profile:
        print(profile(base, tasks[:: max(1, len(tasks) // 200)], 25))
    return 0


if __name__ == "__main__":
    sys.exit(main())
