"""``cosim tune`` as a typed call: the Optuna study, its trials and the held-out check.

compose.cli.tune turns the command line into a :class:`TuneOptions`; :func:`run_tune`
opens (or resumes) the study, runs the trials as seeded mini-sweeps, writes
``best.toml`` and evaluates defaults against the best settings on held-out seeds
(compose.study.tune holds the pure parts: search spaces, objective, aggregation).

Trials are numbered from 1 everywhere a person reads them (the progress lines, the
``best`` line, ``trials.csv``, ``best.toml`` and the ``trials/`` folders): Optuna's own
trial number plus one.
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from compose.study.tune import (
    ParamSpace,
    aggregate,
    current_value,
    overlay_toml,
    success_interval,
)
from protocol.errors import CosimError, ExitCode
from protocol.scenario import Scenario, with_overrides

if TYPE_CHECKING:
    from compose.study.sweep import Grid

__all__ = ["TuneOptions", "require_optuna", "run_tune"]

Objective = Callable[[Mapping[str, float]], float]


@dataclass(frozen=True, slots=True)
class TuneOptions:
    """What ``cosim tune`` tunes, how long, and where it writes."""

    base: Scenario
    """The scenario with the study's fixed overrides (--fix) applied."""
    spaces: tuple[ParamSpace, ...]
    objective: Objective
    objective_text: str
    grid: Grid
    out: Path
    trials: int = 30
    episodes: int = 50
    seed: int = 100001
    eval_seed: int = 200001
    eval_episodes: int = 200
    storage: str | None = None
    """Optuna storage URL; None: sqlite:///OUT/study.db."""
    study_name: str = "cosim-tune"
    workers: int = 1


def require_optuna() -> None:
    """One line naming the extra when Optuna is not installed (before anything is written)."""
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise CosimError('cosim tune needs Optuna: pip install -e ".[tune]"') from None


def run_tune(options: TuneOptions) -> int:
    """Run (or resume) the study, write best.toml, evaluate on held-out seeds."""
    require_optuna()
    for flag, value in (("trials", options.trials), ("episodes", options.episodes)):
        if value < 1:
            raise CosimError(f"--{flag} {value}: must be >= 1")
    out = options.out
    if out.exists() and not out.is_dir():
        raise CosimError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    study = _open_study(options)
    _run_trials(study, options)
    best = study.best_trial
    (out / "best.toml").write_text(overlay_toml(best.params, header=(
        f"cosim tune: best of {len(_complete(study))} trials (trial {best.number + 1}), "
        f"objective {options.objective_text} = {best.value:.4f}\non seeds {options.seed}+, "
        f"{options.episodes} episodes per cell. Apply with --fix KEY=VALUE per line.")))
    print(f"best (trial {best.number + 1}): "
          + " ".join(f"{k}={v!r}" for k, v in best.params.items()) + f" -> {out / 'best.toml'}")
    if options.eval_episodes > 0:
        _evaluate(options, best.params)
    return ExitCode.SUCCESS


def _open_study(options: TuneOptions) -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = options.storage or f"sqlite:///{options.out / 'study.db'}"
    study = optuna.create_study(
        study_name=options.study_name, storage=storage, direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=options.seed), load_if_exists=True)
    # reseeded by the trials already stored, so a resumed study does not repeat its start
    study.sampler = optuna.samplers.TPESampler(seed=options.seed + len(_complete(study)))
    wanted = {s.key: s.distribution() for s in options.spaces}
    for trial in _complete(study):
        if trial.distributions != wanted:
            stored = ", ".join(f"{k}: {v}" for k, v in sorted(trial.distributions.items()))
            raise CosimError(f"study {options.study_name!r} in {storage} was made with other "
                             f"--param ranges ({stored}); use another --study-name or --out")
    return study


def _complete(study: Any) -> list[Any]:
    import optuna

    return list(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))


def _run_trials(study: Any, options: TuneOptions) -> None:
    import optuna

    from compose.study.sweep import run_sweep

    done = len(_complete(study))
    if done:
        print(f"resuming study {options.study_name!r}: {done} trials stored", file=sys.stderr)
    tuning = with_overrides(options.base, {"seed": options.seed})
    spaces = options.spaces
    for _ in range(done, options.trials):
        trial = study.ask({s.key: s.distribution() for s in spaces})
        number = trial.number + 1
        try:
            params = {s.key: trial.params[s.key] for s in spaces}
            scenario = with_overrides(tuning, params)
            rows = run_sweep(scenario, options.grid, options.episodes,
                             options.out / "trials" / f"{number:04d}", options.workers)
            metrics = aggregate(rows, scenario.timeout)
            value = options.objective(metrics)
        except BaseException:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            raise
        for name, figure in metrics.items():
            trial.set_user_attr(name, figure)
        study.tell(trial, value)
        _append(options.out / "trials.csv",
                {"trial": number, **params, **metrics, "objective": value})
        print(f"trial {number}/{options.trials}: "
              + " ".join(f"{key}={_short(v)}" for key, v in params.items())
              + f" -> success {metrics['success']:.3f} time {metrics['time']:.2f} s "
                f"objective {value:.4f} (best {study.best_value:.4f}, trial "
                f"{study.best_trial.number + 1})", file=sys.stderr)


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else repr(value)


def _append(path: Path, row: Mapping[str, Any]) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


def _evaluate(options: TuneOptions, best: Mapping[str, Any]) -> None:
    from compose.study.sweep import run_sweep

    base, out = options.base, options.out
    defaults = {s.key: current_value(base, s.key) for s in options.spaces}
    rows = []
    for label, settings in (("default", defaults), ("tuned", dict(best))):
        for seeds, first, episodes in (("tuning", options.seed, options.episodes),
                                       ("held-out", options.eval_seed, options.eval_episodes)):
            scenario = with_overrides(base, {**settings, "seed": first})
            episode_rows = run_sweep(scenario, options.grid, episodes,
                                     out / "evaluation" / f"{label}-{seeds}", options.workers)
            metrics = aggregate(episode_rows, scenario.timeout)
            lo, hi = success_interval(metrics, len(episode_rows))
            rows.append({"settings": label, "seeds": f"{seeds} ({first}+)",
                         "episodes": len(episode_rows), **metrics, "success_lo": lo,
                         "success_hi": hi, "objective": options.objective(metrics),
                         **{f"value:{k}": v for k, v in settings.items()}})
    with (out / "evaluation.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    _print_evaluation(rows)
    print(f"wrote {out / 'evaluation.csv'}")


def _print_evaluation(rows: list[dict[str, Any]]) -> None:
    print("| settings | seeds | episodes | success [95 % CI] | collision | time (s) | objective |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['settings']} | {r['seeds']} | {r['episodes']} | {r['success']:.3f} "
              f"[{r['success_lo']:.3f}, {r['success_hi']:.3f}] | {r['collision']:.3f} | "
              f"{r['time']:.2f} | {r['objective']:.4f} |")
