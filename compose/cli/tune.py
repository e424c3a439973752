"""``cosim tune``: Optuna over scenario fields, each trial a seeded mini-sweep; then held-out."""

from __future__ import annotations

import argparse
import csv
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from compose.cli.overrides import apply_overrides
from compose.study.tune import (
    DEFAULT_OBJECTIVE,
    METRICS,
    ParamSpace,
    aggregate,
    compile_objective,
    current_value,
    overlay_toml,
    parse_param,
    success_interval,
)
from protocol.errors import CosimError, ExitCode
from protocol.scenario import Scenario, load_scenario, with_overrides

if TYPE_CHECKING:
    from compose.study.sweep import Grid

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
                    "seeds never used for tuning (OUT/evaluation.csv).\n\nObjective names: "
                    + "; ".join(f"{k}: {v}" for k, v in METRICS.items())
                    + "\n\nExample: cosim tune compose/scenarios/paper.toml --obstacles 3,6,9 "
                      "--param planner.params.critical_radius=1:6 "
                      "--param planner.params.safe_zone_distance=0.125:1.0 "
                      "--param planner.speed=0.5:2 "
                      "--trials 40 --episodes 50 --out results/tune")
    p.add_argument("scenario", help="base scenario TOML file")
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

    for flag in ("trials", "episodes"):
        if getattr(args, flag) < 1:
            raise CosimError(f"--{flag} must be >= 1")
    base = apply_overrides(load_scenario(args.scenario), args.fix)
    spaces = [parse_param(text, base) for text in args.param]
    objective = compile_objective(args.objective)
    grid = Grid((("obstacles.count", tuple(parse_range(args.obstacles))),)
                if args.obstacles else ())
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CosimError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    study = _open_study(args, out, spaces)
    tuning = with_overrides(base, {"seed": args.seed})
    _run_trials(study, args, spaces, tuning, grid, objective, out)
    best = study.best_trial
    (out / "best.toml").write_text(overlay_toml(best.params, header=(
        f"cosim tune: best of {len(_complete(study))} trials (trial {best.number}), "
        f"objective {args.objective} = {best.value:.4f}\non seeds {args.seed}+, "
        f"{args.episodes} episodes per cell. Apply with --fix KEY=VALUE per line.")))
    print(f"best (trial {best.number}): "
          + " ".join(f"{k}={v!r}" for k, v in best.params.items()) + f" -> {out / 'best.toml'}")
    if args.eval_episodes > 0:
        _evaluate(args, base, grid, best.params, spaces, objective, out)
    return ExitCode.SUCCESS


def _open_study(args: argparse.Namespace, out: Path, spaces: list[ParamSpace]) -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = args.storage or f"sqlite:///{out / 'study.db'}"
    study = optuna.create_study(
        study_name=args.study_name, storage=storage, direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=args.seed), load_if_exists=True)
    # reseeded by the trials already stored, so a resumed study does not repeat its start
    study.sampler = optuna.samplers.TPESampler(seed=args.seed + len(_complete(study)))
    wanted = {s.key: s.distribution() for s in spaces}
    for trial in _complete(study):
        if trial.distributions != wanted:
            stored = ", ".join(f"{k}: {v}" for k, v in sorted(trial.distributions.items()))
            raise CosimError(f"study {args.study_name!r} in {storage} was made with other "
                             f"--param ranges ({stored}); use another --study-name or --out")
    return study


def _complete(study: Any) -> list[Any]:
    import optuna

    return list(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))


def _run_trials(study: Any, args: argparse.Namespace, spaces: list[ParamSpace],
                tuning: Scenario, grid: Grid, objective: Any, out: Path) -> None:
    import optuna

    from compose.study.sweep import run_sweep

    done = len(_complete(study))
    if done:
        print(f"resuming study {args.study_name!r}: {done} trials stored", file=sys.stderr)
    log = out / "trials.csv"
    for k in range(done, args.trials):
        trial = study.ask({s.key: s.distribution() for s in spaces})
        try:
            params = {s.key: trial.params[s.key] for s in spaces}
            scenario = with_overrides(tuning, params)
            rows = run_sweep(scenario, grid, args.episodes, out / "trials" / f"{trial.number:04d}",
                             args.workers)
            metrics = aggregate(rows, scenario.timeout)
            value = objective(metrics)
        except BaseException:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            raise
        for name, figure in metrics.items():
            trial.set_user_attr(name, figure)
        study.tell(trial, value)
        _append(log, {"trial": trial.number, **params, **metrics, "objective": value})
        print(f"trial {k + 1}/{args.trials}: "
              + " ".join(f"{key}={_short(v)}" for key, v in params.items())
              + f" -> success {metrics['success']:.3f} time {metrics['time']:.2f} s "
                f"objective {value:.4f} (best {study.best_value:.4f})", file=sys.stderr)


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else repr(value)


def _append(path: Path, row: Mapping[str, Any]) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


def _evaluate(args: argparse.Namespace, base: Scenario, grid: Grid, best: Mapping[str, Any],
              spaces: list[ParamSpace], objective: Any, out: Path) -> None:
    from compose.study.sweep import run_sweep

    defaults = {s.key: current_value(base, s.key) for s in spaces}
    rows = []
    for label, settings in (("default", defaults), ("tuned", dict(best))):
        for seeds, first, episodes in (("tuning", args.seed, args.episodes),
                                       ("held-out", args.eval_seed, args.eval_episodes)):
            scenario = with_overrides(base, {**settings, "seed": first})
            episode_rows = run_sweep(scenario, grid, episodes,
                                     out / "evaluation" / f"{label}-{seeds}", args.workers)
            metrics = aggregate(episode_rows, scenario.timeout)
            lo, hi = success_interval(metrics, len(episode_rows))
            rows.append({"settings": label, "seeds": f"{seeds} ({first}+)",
                         "episodes": len(episode_rows), **metrics, "success_lo": lo,
                         "success_hi": hi, "objective": objective(metrics),
                         **{f"value:{k}": v for k, v in settings.items()}})
    with (out / "evaluation.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print("| settings | seeds | episodes | success [95 % CI] | collision | time (s) | objective |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['settings']} | {r['seeds']} | {r['episodes']} | {r['success']:.3f} "
              f"[{r['success_lo']:.3f}, {r['success_hi']:.3f}] | {r['collision']:.3f} | "
              f"{r['time']:.2f} | {r['objective']:.4f} |")
    print(f"wrote {out / 'evaluation.csv'}")
