"""Where a tracker sweep's time goes besides its frames: per process and per episode.

In a fresh process, in its CPU time (what a loaded machine's other jobs do not add to):
the imports a sweep worker needs, the first episode's extra over a typical one (the
compiled loops' load and probes, numba's set-up), and per episode each part of building
it (the trial's scenario, the World with its obstacle trajectories, the observer, the
planner, the links) and the frames' loop, over ``--trials`` episodes per cell of the
tracker sweep at 10 obstacles (r_ca 2-6 m). ``--baseline REF`` runs REF's code and this
checkout's side by side (benchmarks/baseline.py), each side's lower figure of
``--rounds``; ``--csv`` writes the rows.

    python benchmarks/sweep_costs.py --trials 8 --baseline bdd2bd0 --rounds 2 --csv costs.csv
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Rows, side_by_side, without, write_csv  # noqa: E402

SCENARIO = Path(__file__).resolve().parent.parent / "compose" / "scenarios" / "paper.toml"


def _timed(func: Callable[..., Any], spent: list[float]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.process_time()
        try:
            return func(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - start
    return wrapper


def _parts() -> list[tuple[str, Any, str]]:
    """(part, owner, attribute) of each timed call of an episode's set-up and loop."""
    from compose.run import inprocess
    from compose.study import sweep

    scenario = "episode_scenario" if hasattr(sweep, "episode_scenario") else "with_overrides"
    return [("the trial's scenario", sweep, scenario),
            ("World (obstacle trajectories)", inprocess, "World"),
            ("observer", inprocess, "make_observer"),
            ("planner", inprocess, "build_planner"),
            ("links", inprocess, "EpisodeLinks"),
            ("the frames' loop", inprocess, "_run")]


def measure(trials: int, perception: str) -> Rows:
    """The rows of one side, in this (fresh) process."""
    start = time.process_time()
    from compose.study.sweep import Grid, episode_row, tasks_of
    from protocol.scenario import load_scenario, with_overrides
    imports = time.process_time() - start
    base = with_overrides(load_scenario(SCENARIO), {"sensor.perception": perception})
    grid = Grid((("obstacles.count", (10,)),
                 ("planner.params.critical_radius", (2.0, 3.0, 4.0, 5.0, 6.0))))
    tasks = tasks_of(base, grid, trials)
    first = time.process_time()
    episode_row((base, tasks[0], None))
    first = time.process_time() - first
    parts = _parts()
    spent = [[0.0] for _ in parts]
    saved = [getattr(owner, name) for _, owner, name in parts]
    for (_, owner, name), func, cell in zip(parts, saved, spent, strict=True):
        setattr(owner, name, _timed(func, cell))
    try:
        start, frames = time.process_time(), 0
        for task in tasks[1:]:
            frames += int(episode_row((base, task, None))[1]["ticks"])
        total = time.process_time() - start
    finally:
        for (_, owner, name), func in zip(parts, saved, strict=True):
            setattr(owner, name, func)
    n = len(tasks) - 1
    rows: Rows = [{"cost": "imports", "unit": "s per process", "value": round(imports, 3)},
                  {"cost": "first episode's extra (compiled loops)", "unit": "s per process",
                   "value": round(first - total / n, 3)},
                  {"cost": "episode (all of it)", "unit": "ms per episode",
                   "value": round(1e3 * total / n, 3)}]
    rows += [{"cost": part, "unit": "ms per episode", "value": round(1e3 * cell[0] / n, 3)}
             for (part, _, _), cell in zip(parts, spent, strict=True)]
    rows.append({"cost": "frames per episode", "unit": "frames", "value": round(frames / n, 1)})
    return rows


def compare(args: argparse.Namespace, argv: list[str]) -> Rows:
    """Both codes' rows, each side's lower figure of the rounds."""
    common = without(argv, ("--baseline", "--rounds", "--csv"))
    pairs = side_by_side(Path(__file__), args.baseline, common, args.rounds,
                         lambda r: (r["cost"],))
    rows: Rows = []
    for k, first in enumerate(pairs[0][1]):
        old = min(p[0][k]["value"] for p in pairs)
        new = min(p[1][k]["value"] for p in pairs)
        rows.append({"cost": first["cost"], "unit": first["unit"], "baseline": args.baseline,
                     "old": old, "new": new})
        print(f"{first['cost']:<40} {old:>9} -> {new:>9} {first['unit']}")
    return rows


def main() -> int:
    argv = sys.argv[1:]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=8, help="episodes per cell (default: 8)")
    p.add_argument("--perception", choices=("ideal", "tracker"), default="tracker",
                   help="the planner's tracks (default: tracker, the drone's)")
    p.add_argument("--baseline", metavar="REF", default=None,
                   help="also run REF's code, side by side")
    p.add_argument("--rounds", type=int, default=1, help="with --baseline: runs per side")
    p.add_argument("--csv", type=Path, default=None, help="write the rows here")
    p.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.baseline is not None:
        rows = compare(args, argv)
    else:
        rows = measure(args.trials, args.perception)
        if args.json:
            print(json.dumps(rows))
            return 0
        for r in rows:
            print(f"{r['cost']:<40} {r['value']:>9} {r['unit']}")
    if args.csv is not None:
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
