"""Sweep throughput on the Fig. 5 grid: episodes/s and frames/s per core.

Runs ``--trials`` episodes per cell of the paper's grid (obstacles 1-10 x r_ca 2-6) with
one worker and with ``--workers``, and projects the time of the full 1000-trial grid
(50,000 episodes). ``--perception tracker`` sweeps with the drone's tracks instead of the
paper's ideal perception; ``--obstacles N`` keeps only the cells with N obstacles.
``--baseline REF`` runs REF's code and this checkout's side by side on one worker
(benchmarks/baseline.py) and prints the ratio; ``--csv`` writes that row. With
``--interleave CHUNKS`` the two sides run at once, each episode after the first in one
of CHUNKS turns taken in alternation, and the row adds the quartiles of the turns'
ratios: on a shared machine whose speed moves by a third from one minute to the next,
the figure to trust. ``--profile``
adds a cProfile of one worker's share, by cumulative time; ``--stages CSV`` times each
stage of the in-process frame (observer, and within it the sensor model, the tracker and
the track messages; tracking metrics; planner; world) on one worker and writes the mean
per frame and the share of the episodes' time (with ``--baseline``, on both codes), in
CPU time of the process. With ``--baseline`` the row also gives each side's episodes per
CPU second: on a machine shared with other jobs, the figure their load does not inflate;
and the first episode apart (what a worker pays once: loading the compiled loops) from
the episodes/s after it (what a long sweep runs at).

    python benchmarks/sweep_throughput.py --trials 20
    python benchmarks/sweep_throughput.py --perception tracker --obstacles 10 --trials 40 \
        --baseline bdd2bd0 --rounds 2
    python benchmarks/sweep_throughput.py --perception tracker --obstacles 10 --trials 200 \
        --baseline bdd2bd0 --interleave 50
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import os
import platform
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Rows, interleaved, side_by_side, without, write_csv  # noqa: E402

from compose.study.sweep import Grid, SweepTask, episode_row, execute, tasks_of  # noqa: E402
from protocol.scenario import Scenario, load_scenario, with_overrides  # noqa: E402

SCENARIO = Path(__file__).resolve().parent.parent / "compose" / "scenarios" / "paper.toml"
GRID = Grid((("obstacles.count", tuple(range(1, 11))),
             ("planner.params.critical_radius", (2.0, 3.0, 4.0, 5.0, 6.0))))
FULL_EPISODES = 50_000


def measure(base: Scenario, tasks: list[SweepTask], workers: int) -> tuple[float, int]:
    """Wall seconds and total frames for ``tasks`` on ``workers`` processes."""
    wall, _, frames = measure_cpu(base, tasks, workers)
    return wall, frames


def measure_cpu(base: Scenario, tasks: list[SweepTask], workers: int
                ) -> tuple[float, float, int]:
    """Wall seconds, this process's CPU seconds (the whole sweep's on one worker: what
    the other jobs of a loaded machine do not add to) and total frames for ``tasks``."""
    start, cpu = time.perf_counter(), time.process_time()
    rows = execute((base, None), tasks, (workers, "local", None), None, 0)
    frames = sum(int(row["ticks"]) for _, row in rows)
    return time.perf_counter() - start, time.process_time() - cpu, frames


def profile(base: Scenario, tasks: list[SweepTask], top: int) -> str:
    prof = cProfile.Profile()
    prof.enable()
    for task in tasks:
        episode_row((base, task, None))
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def _stage_targets() -> list[tuple[str, Any, str]]:
    """(stage, owner, attribute) of each function timed by ``--stages``, outermost first."""
    from compose.run import inprocess
    from uav_observer import observer
    from uav_observer.metrics import TrackingMetrics
    from uav_observer.tracker import Tracker
    from world_sim.world import World

    return [("observer frame", inprocess, "observe"),
            ("observer: sensor model", observer, "sense"),
            ("observer: tracker", Tracker, "update"),
            ("observer: track messages", observer, "to_protocol_tracks"),
            # with the obstacles in view found inside it where the code has add_in_view
            ("tracking metrics", TrackingMetrics,
             "add_in_view" if hasattr(TrackingMetrics, "add_in_view") else "add"),
            ("planner and its links", inprocess, "_plan_over_links"),
            ("world step", World, "step")]


def _timed(func: Callable[..., Any], spent: list[float]) -> Callable[..., Any]:
    # CPU time of this process: the slices the scheduler gives other jobs do not count
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.process_time()
        try:
            return func(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - start
    return wrapper


def stages(base: Scenario, tasks: list[SweepTask]) -> Rows:
    """Mean time per frame (us) of each stage over ``tasks`` run in this process, and its
    share of the episodes' wall time, after one untimed episode (imports, compiling)."""
    episode_row((base, tasks[0], None))
    targets = _stage_targets()
    spent = [[0.0] for _ in targets]
    saved = [getattr(owner, name) for _, owner, name in targets]
    for (_, owner, name), func, cell in zip(targets, saved, spent, strict=True):
        setattr(owner, name, _timed(func, cell))
    try:
        start, frames = time.process_time(), 0
        for task in tasks:
            frames += int(episode_row((base, task, None))[1]["ticks"])
        wall = time.process_time() - start
    finally:
        for (_, owner, name), func in zip(targets, saved, strict=True):
            setattr(owner, name, func)
    rows: Rows = [{"stage": "episode (all of it)", "us_per_frame": round(1e6 * wall / frames, 1),
                   "share": 1.0}]
    rows += [{"stage": stage, "us_per_frame": round(1e6 * cell[0] / frames, 1),
              "share": round(cell[0] / wall, 3)} for (stage, _, _), cell in zip(targets, spent,
                                                                                strict=True)]
    return rows


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20, help="episodes per cell (default: 20)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: all cores, %(default)s)")
    p.add_argument("--perception", choices=("ideal", "tracker"), default="ideal",
                   help="the planner's tracks (default: ideal, the paper's)")
    p.add_argument("--obstacles", type=int, default=None,
                   help="only the cells with this many obstacles (default: 1-10)")
    p.add_argument("--baseline", metavar="REF", default=None,
                   help="also run REF's code on one worker, side by side, and print the ratio")
    p.add_argument("--rounds", type=int, default=1,
                   help="with --baseline: alternating runs per side (default: 1)")
    p.add_argument("--csv", type=Path, default=None, help="with --baseline: write the row here")
    p.add_argument("--profile", action="store_true", help="print a cProfile of one worker")
    p.add_argument("--stages", type=Path, default=None, metavar="CSV",
                   help="time each stage of the frame on one worker and write it here "
                        "(with --baseline: both codes, side by side)")
    p.add_argument("--interleave", type=int, default=None, metavar="CHUNKS",
                   help="with --baseline: run both sides at once, CHUNKS turns each of an "
                        "equal share of the episodes after the first, alternating (instead "
                        "of --rounds whole runs): a slow spell of the machine falls on both")
    p.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.interleave is not None:
        if args.interleave < 1:
            p.error(f"--interleave: {args.interleave} turns; at least 1")
        if args.baseline is None and not args.serve:
            p.error("--interleave runs two codes side by side: give --baseline REF")
        if args.stages is not None:
            p.error("--interleave times whole episodes; --stages takes --rounds instead")
    return args


def setup(args: argparse.Namespace) -> tuple[Scenario, list[SweepTask]]:
    """The base scenario and the sweep's episodes."""
    base = with_overrides(load_scenario(SCENARIO), {"sensor.perception": args.perception})
    grid = GRID if args.obstacles is None else Grid(
        (("obstacles.count", (args.obstacles,)), GRID.axes[1]))
    return base, tasks_of(base, grid, args.trials)


def compare(args: argparse.Namespace, argv: list[str]) -> Rows:
    """Episodes/s of the old and the new code on one worker: the best round of each."""
    common = [*without(argv, ("--baseline", "--rounds", "--csv", "--workers")), "--workers", "1"]
    pairs = side_by_side(Path(__file__), args.baseline, common, args.rounds,
                         lambda r: (r["episodes"], r["frames"]))
    old = max(p[0][0]["episodes_per_s"] for p in pairs)
    new = max(p[1][0]["episodes_per_s"] for p in pairs)
    cpu = [max(p[side][0].get("episodes_per_cpu_s", math.nan) for p in pairs)
           for side in (0, 1)]
    row = {"perception": args.perception, "obstacles": args.obstacles or "1-10",
           "episodes": pairs[0][1][0]["episodes"], "baseline": args.baseline,
           "old_episodes_per_s": round(old, 2), "new_episodes_per_s": round(new, 2),
           "speedup": round(new / old, 2),
           "old_ms_per_frame": round(1e3 * pairs[0][0][0]["episodes"] / old
                                     / pairs[0][0][0]["frames"], 4),
           "new_ms_per_frame": round(1e3 * pairs[0][1][0]["episodes"] / new
                                     / pairs[0][1][0]["frames"], 4),
           "old_episodes_per_cpu_s": round(cpu[0], 2), "new_episodes_per_cpu_s": round(cpu[1], 2),
           "cpu_speedup": round(cpu[1] / cpu[0], 2)}
    warm = [max(p[side][0]["warm_episodes_per_s"] for p in pairs) for side in (0, 1)]
    first = [min(p[side][0]["first_episode_s"] for p in pairs) for side in (0, 1)]
    row.update({"old_warm_episodes_per_s": round(warm[0], 2),
                "new_warm_episodes_per_s": round(warm[1], 2),
                "warm_speedup": round(warm[1] / warm[0], 2),
                "old_first_episode_s": round(first[0], 3),
                "new_first_episode_s": round(first[1], 3)})
    print(f"{row['episodes']} episodes, {args.perception} perception, one worker: "
          f"{old:.1f} -> {new:.1f} episodes/s ({row['speedup']:.2f}x); per CPU second "
          f"{cpu[0]:.1f} -> {cpu[1]:.1f} ({row['cpu_speedup']:.2f}x); after the first "
          f"episode ({first[0]:.2f} -> {first[1]:.2f} s) {warm[0]:.1f} -> {warm[1]:.1f} "
          f"({row['warm_speedup']:.2f}x)")
    return [row]


def serve(base: Scenario, tasks: list[SweepTask], chunks: int) -> None:
    """One side of ``--interleave``: the first episode at once, then chunk k of the rest
    for each k read on stdin; a JSON line on stdout for each (baseline.interleaved)."""
    first_wall, first_cpu, _ = measure_cpu(base, tasks[:1], 1)
    print(json.dumps({"first_episode_s": first_wall, "first_episode_cpu_s": first_cpu}),
          flush=True)
    rest = tasks[1:]
    size = math.ceil(len(rest) / chunks)
    for line in sys.stdin:
        part = rest[int(line) * size:(int(line) + 1) * size]
        wall, cpu, frames = measure_cpu(base, part, 1)
        print(json.dumps({"episodes": len(part), "frames": frames, "wall_s": wall,
                          "cpu_s": cpu}), flush=True)


def compare_interleaved(args: argparse.Namespace, argv: list[str]) -> Rows:
    """Episodes/s of the old and the new code, both sides at once, chunk by chunk."""
    common = [*without(argv, ("--baseline", "--rounds", "--csv", "--workers")),
              "--workers", "1"]
    (old_ready, old), (new_ready, new) = interleaved(Path(__file__), args.baseline, common,
                                                     args.interleave)
    if [c["frames"] for c in old] != [c["frames"] for c in new]:
        raise SystemExit("interleave: the two sides ran different episodes")
    episodes = sum(c["episodes"] for c in new)
    wall = [sum(c["wall_s"] for c in side) for side in (old, new)]
    cpu = [sum(c["cpu_s"] for c in side) for side in (old, new)]
    first = [old_ready["first_episode_s"], new_ready["first_episode_s"]]
    # each chunk's ratio: the spread says how much the machine moved within a turn
    ratios = sorted(o["cpu_s"] / n["cpu_s"] for o, n in zip(old, new, strict=True)
                    if n["cpu_s"] > 0)
    quartile = statistics.quantiles(ratios, n=4) if len(ratios) >= 2 else ratios * 3
    whole = [(episodes + 1) / (first[i] + wall[i]) for i in (0, 1)]
    row = {"perception": args.perception, "obstacles": args.obstacles or "1-10",
           "episodes": episodes + 1, "baseline": args.baseline, "chunks": args.interleave,
           "old_episodes_per_s": round(whole[0], 2), "new_episodes_per_s": round(whole[1], 2),
           "speedup": round(whole[1] / whole[0], 2),
           "old_warm_episodes_per_s": round(episodes / wall[0], 2),
           "new_warm_episodes_per_s": round(episodes / wall[1], 2),
           "warm_speedup": round(wall[0] / wall[1], 2),
           "warm_cpu_speedup": round(cpu[0] / cpu[1], 2),
           "chunk_speedup_p25": round(quartile[0], 2),
           "chunk_speedup_median": round(quartile[1], 2),
           "chunk_speedup_p75": round(quartile[2], 2),
           "old_first_episode_s": round(first[0], 3), "new_first_episode_s": round(first[1], 3)}
    print(f"{row['episodes']} episodes, {args.perception} perception, both sides at once in "
          f"{args.interleave} turns: {whole[0]:.1f} -> {whole[1]:.1f} episodes/s "
          f"({row['speedup']:.2f}x); after the first episode ({first[0]:.2f} -> "
          f"{first[1]:.2f} s) {row['old_warm_episodes_per_s']:.1f} -> "
          f"{row['new_warm_episodes_per_s']:.1f} ({row['warm_speedup']:.2f}x, CPU "
          f"{row['warm_cpu_speedup']:.2f}x; the turns' quartiles {quartile[0]:.2f} / "
          f"{quartile[1]:.2f} / {quartile[2]:.2f}x)")
    return [row]


def compare_stages(args: argparse.Namespace, argv: list[str]) -> Rows:
    """``--stages`` on the old and the new code: each stage's lower mean of the rounds."""
    common = without(argv, ("--baseline", "--rounds", "--workers"))
    pairs = side_by_side(Path(__file__), args.baseline, common, args.rounds,
                         lambda r: (r["stage"],))
    rows: Rows = []
    for k, first in enumerate(pairs[0][1]):
        old = min(p[0][k]["us_per_frame"] for p in pairs)
        new = min(p[1][k]["us_per_frame"] for p in pairs)
        rows.append({"stage": first["stage"], "baseline": args.baseline,
                     "old_us_per_frame": old, "new_us_per_frame": new,
                     "old_share": min(p[0][k]["share"] for p in pairs),
                     "new_share": min(p[1][k]["share"] for p in pairs),
                     "speedup": round(old / new, 2)})
        print(f"{first['stage']:<26} {old:>8.1f} -> {new:>8.1f} us/frame")
    return rows


def main() -> int:
    argv = sys.argv[1:]
    args = parse_args(argv)
    if args.baseline is not None and args.stages is not None:
        write_csv(args.stages, compare_stages(args, argv))
        return 0
    if args.baseline is not None:
        rows = (compare(args, argv) if args.interleave is None
                else compare_interleaved(args, argv))
        if args.csv is not None:
            write_csv(args.csv, rows)
        return 0
    base, tasks = setup(args)
    if args.serve:
        serve(base, tasks, args.interleave or 1)
        return 0
    if args.stages is not None:
        rows = stages(base, tasks)
        if args.json:
            print(json.dumps(rows))
            return 0
        for r in rows:
            print(f"{r['stage']:<26} {r['us_per_frame']:>8.1f} us/frame  {r['share']:>6.1%}")
        write_csv(args.stages, rows)
        return 0
    if args.json:
        # the first episode apart: what a worker pays once (loading compiled loops)
        first_wall, first_cpu, first_frames = measure_cpu(base, tasks[:1], 1)
        wall, cpu, frames = measure_cpu(base, tasks[1:], 1)
        print(json.dumps([{"episodes": len(tasks), "frames": first_frames + frames,
                           "episodes_per_s": len(tasks) / (first_wall + wall),
                           "episodes_per_cpu_s": len(tasks) / (first_cpu + cpu),
                           "first_episode_s": first_wall,
                           "warm_episodes_per_s": (len(tasks) - 1) / wall}]))
        return 0
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}; {len(tasks)} episodes "
          f"({args.trials} per cell x {len(tasks) // args.trials} cells), "
          f"{args.perception} perception")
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
