"""``cosim sweep``: seeded Monte Carlo over a grid, with a summary table and Fig. 5."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from protocol.errors import ExitCode, ScenarioError

if TYPE_CHECKING:  # the sweep machinery (scipy, matplotlib) loads when run runs
    from compose.study.sweep import Grid

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "sweep", help="seeded Monte Carlo episodes over a parameter grid (Fig. 5)",
        description="Run TRIALS in-process episodes per cell of a grid and write "
                    "OUT/episodes.csv (one row per episode), OUT/timing.csv, "
                    "OUT/summary.csv (ratios with 95 % Wilson intervals) and the figure "
                    "(OUT/fig5.png for an obstacle sweep, else OUT/success-vs-<key>.png). "
                    "Example: cosim sweep compose/scenarios/paper.toml --obstacles 1-10 "
                    "--critical-radius 2,3,4,5,6 --trials 200 --out results/")
    p.add_argument("scenario", help="base scenario TOML file, or a shipped one's name")
    p.add_argument("--obstacles", metavar="RANGE", help="obstacle counts, e.g. 1-10 or 1,5,10")
    p.add_argument("--critical-radius", metavar="LIST", help="r_ca values (m) of the paper planner "
                   "(planner.params.critical_radius), e.g. 2,3,4,5,6")
    p.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2",
                   help="sweep any scenario field over values (repeatable), "
                        "e.g. --set planner.name=paper,straight")
    p.add_argument("--fix", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field for the whole sweep (not an axis)")
    p.add_argument("--trials", type=int, default=200, help="episodes per cell (default: 200)")
    p.add_argument("--random-layout", type=float, metavar="METRES",
                   help="each trial draws its own start and goal (one leg), uniform in the "
                        "map and at least METRES apart, from its seed")
    p.add_argument("--seed", type=int, help="base seed: trial i uses seed + i "
                                            "(default: the scenario's)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: all cores, %(default)s)")
    p.add_argument("--out", default="results", help="output folder (default: %(default)s)")
    p.add_argument("--resume", action="store_true",
                   help="keep the episodes already in OUT/episodes.csv and run the rest")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the sweep already in OUT (without it, or --resume, a "
                        "folder that holds one is refused)")
    p.add_argument("--executor", choices=["local", "dask"], default="local",
                   help="local: worker processes on this machine; dask: a dask.distributed "
                        "cluster (pip install -e \".[cluster]\") (default: %(default)s)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="with --executor dask: the scheduler, e.g. tcp://10.0.0.5:8786 "
                        "(default: a LocalCluster of --workers processes)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help="progress bar with ETA on stderr (default: on)")
    p.add_argument("--plot-x", metavar="KEY",
                   help="swept key on the figure's x axis (default: the numeric axis with "
                        "the most values); the figure is OUT/fig5.png for obstacles.count, "
                        "else OUT/success-vs-<key>.png")
    p.set_defaults(handler=run)


def grid_of(args: argparse.Namespace) -> Grid:
    from compose.cli.overrides import parse_assignment
    from compose.study.sweep import Grid, parse_range

    axes: list[tuple[str, tuple[Any, ...]]] = []
    if args.obstacles:
        axes.append(("obstacles.count", tuple(parse_range(args.obstacles))))
    if args.critical_radius:
        values = parse_range(args.critical_radius)
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            raise ScenarioError(f"--critical-radius {args.critical_radius!r}: expected numbers "
                                "in metres, e.g. 2,3,4,5,6")
        axes.append(("planner.params.critical_radius", tuple(float(v) for v in values)))
    for text in args.set:
        key, listed = parse_assignment(text)
        try:
            axes.append((key, tuple(parse_range(listed))))
        except ScenarioError as exc:
            raise ScenarioError(f"--set {key}: {exc}") from None
    return Grid(tuple(axes))


def _check_sweep_flags(args: argparse.Namespace, out: Path) -> None:
    """Refuse, in one line, what would lose work or cannot run."""
    if args.workers < 1:
        raise ScenarioError(f"--workers {args.workers}: must be >= 1")
    if args.resume and args.overwrite:
        raise ScenarioError("--resume and --overwrite: choose one")
    if args.scheduler is not None and args.executor != "dask":
        raise ScenarioError("--scheduler needs --executor dask")
    if (out / "episodes.csv").exists() and not (args.resume or args.overwrite):
        raise ScenarioError(f"{out} already holds a sweep: --resume to finish it, "
                            "--overwrite to replace it, or another --out")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from compose.cli.overrides import apply_overrides
    from compose.run.shipped import load_named
    from compose.study.compare import PLANNER, compare_sweep
    from compose.study.summary import format_table, plot_fig5, summarise, write_summary
    from compose.study.sweep import run_sweep

    if args.trials < 1:
        print("cosim sweep: error: --trials must be >= 1", file=sys.stderr)
        return ExitCode.BAD_INPUT
    base = apply_overrides(load_named(args.scenario), args.fix, args.seed)
    grid = grid_of(args)
    if args.plot_x is not None and args.plot_x not in grid.keys:
        raise ScenarioError(f"--plot-x {args.plot_x}: not a swept key (swept: "
                            f"{', '.join(grid.keys) or 'none'})")
    out = Path(args.out)
    _check_sweep_flags(args, out)

    def bar(stream: Iterable[Any], total: int, already: int) -> Iterable[Any]:
        wrapped: Iterable[Any] = tqdm(stream, total=total + already, initial=already, unit="ep",
                    dynamic_ncols=True, file=sys.stderr)
        return wrapped

    try:
        rows = run_sweep(base, grid, args.trials, out, args.workers, args.resume,
                         bar if args.progress else None, layout=args.random_layout,
                         executor=args.executor, scheduler=args.scheduler)
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished episodes are kept in {out / 'episodes.csv'}; "
              "run the same command with --resume to continue", file=sys.stderr)
        return ExitCode.STOPPED
    keys = grid.keys
    if not rows:
        print("cosim sweep: no episodes ran", file=sys.stderr)
        return ExitCode.BAD_INPUT
    summary = summarise(rows, keys)
    write_summary(out / "summary.csv", summary)
    print(format_table(summary, keys))
    if PLANNER in keys:
        print(compare_sweep(out, keys, f"{base.name}: planners ({args.trials} trials per cell)"))
        print(f"wrote {out / 'compare.csv'}, {out / 'compare.png'}")
    if keys:
        from compose.study.sweep_figure import figure_name, x_axis

        x_key = args.plot_x or x_axis(summary, keys)
        figure = out / figure_name(x_key)
        plot_fig5(figure, summary, keys, x_key=x_key,
                  title=f"{base.name}: success ({args.trials} trials per cell)")
        print(f"wrote {out / 'episodes.csv'}, {out / 'summary.csv'}, {figure}")
    return ExitCode.SUCCESS
