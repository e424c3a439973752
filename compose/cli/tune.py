"""``cosim tune``: Optuna over scenario fields, each trial a seeded mini-sweep; then held-out."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from compose.cli.overrides import apply_overrides
from compose.run.shipped import load_named
from compose.study.tune import DEFAULT_OBJECTIVE, METRICS, compile_objective, parse_param

__all__ = ["add_parser"]

TUNING_SEED = 100001
HELD_OUT_SEED = 200001


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "tune", help="tune scenario fields with Optuna, then check on held-out seeds",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Each trial runs EPISODES seeded in-process episodes per obstacle count "
                    "(the same tuning seeds every trial) with the values Optuna suggests, "
                    "and scores them with --objective. The study is stored in --storage "
                    "(default OUT/study.db), so the same command resumes it. The best "
                    "settings go to OUT/best.toml; then defaults and best run on held-out "
                    "seeds never used for tuning (OUT/evaluation.csv). Trials are numbered "
                    "from 1. Needs the [tune] extra (pip install -e \".[tune]\").\n\n"
                    "Objective names: "
                    + "; ".join(f"{k}: {v}" for k, v in METRICS.items())
                    + "\n\nExample: cosim tune compose/scenarios/paper.toml --obstacles 3,6,9 "
                      "--param planner.params.critical_radius=1:6 "
                      "--param planner.params.safe_zone_distance=0.125:1.0 "
                      "--param planner.speed=0.5:2 "
                      "--trials 40 --episodes 50 --out results/tune")
    p.add_argument("scenario", help="base scenario TOML file, or a shipped one's name")
    p.add_argument("--param", action="append", required=True, metavar="KEY=LO:HI|A,B",
                   help="a tuned field: a float or int range (LO:HI, LO:HI:log) or choices "
                        "(A,B,C); repeatable")
    p.add_argument("--objective", default=DEFAULT_OBJECTIVE,
                   help="expression to maximise (default: %(default)r)")
    p.add_argument("--obstacles", metavar="RANGE", help="obstacle counts each trial runs, "
                                                       "e.g. 1-10 (default: the scenario's)")
    p.add_argument("--fix", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field for the whole study")
    p.add_argument("--trials", type=int, default=30, help="Optuna trials in all, counting "
                                                          "those already stored (default: 30)")
    p.add_argument("--episodes", type=int, default=50,
                   help="episodes per obstacle count per trial (default: 50)")
    p.add_argument("--seed", type=int, default=TUNING_SEED,
                   help="first tuning seed; also seeds the sampler (default: %(default)s)")
    p.add_argument("--eval-seed", type=int, default=HELD_OUT_SEED,
                   help="first held-out seed (default: %(default)s)")
    p.add_argument("--eval-episodes", type=int, default=200,
                   help="held-out episodes per obstacle count (default: 200; 0 skips)")
    p.add_argument("--storage", help="Optuna storage URL (default: sqlite:///OUT/study.db)")
    p.add_argument("--study-name", default="cosim-tune", help="(default: %(default)s)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: %(default)s)")
    p.add_argument("--out", default="tune", help="output folder (default: %(default)s)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from compose.study.sweep import Grid, parse_range  # the episode machinery loads on use
    from compose.study.tune_study import TuneOptions, require_optuna, run_tune

    require_optuna()
    base = apply_overrides(load_named(args.scenario), args.fix)
    grid = Grid((("obstacles.count", tuple(parse_range(args.obstacles))),)
                if args.obstacles else ())
    return run_tune(TuneOptions(
        base=base, spaces=tuple(parse_param(text, base) for text in args.param),
        objective=compile_objective(args.objective), objective_text=args.objective,
        grid=grid, out=Path(args.out), trials=args.trials, episodes=args.episodes,
        seed=args.seed, eval_seed=args.eval_seed, eval_episodes=args.eval_episodes,
        storage=args.storage, study_name=args.study_name, workers=args.workers))
