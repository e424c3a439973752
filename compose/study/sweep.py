"""Seeded Monte Carlo sweeps of in-process episodes over a parameter grid (paper Fig. 5).

Trial i of every cell uses seed ``base_seed + i``, so cells share their random worlds
(common random numbers): the difference between two cells is the parameter, not luck.
Rows are appended and flushed as episodes finish, so an interrupted sweep keeps its work
and ``resume`` skips it; at the end the file is rewritten in grid order, so the same
arguments always give the same ``episodes.csv``. Wall-clock figures (planner time per
frame) go to ``timing.csv`` because they differ from run to run.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import multiprocessing
import re
import signal
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from compose.cli.overrides import parse_value
from compose.run.episode_links import link_columns
from compose.run.fleet_inprocess import check_planners, fleet_columns, fleet_row
from compose.run.inprocess import run_episode
from compose.run.layout import random_layout
from protocol.errors import CosimError, ScenarioError
from protocol.fleet import is_fleet
from protocol.maps import mapping_on
from protocol.scenario import Scenario, from_dict, to_dict, with_overrides
from ugv_planner.planner import Capability
from ugv_planner.registry import capabilities_of, find_planner, make_planner

__all__ = ["Grid", "SweepTask", "parse_range", "run_sweep", "tasks_of"]

_NUMBER_RANGE = re.compile(r"\s*(-?\d+(?:\.\d*)?)\s*-\s*(-?\d+(?:\.\d*)?)\s*")
OUTCOMES = ("success", "collision", "timeout")
RESULT_COLUMNS = ["outcome", "time", "path_length", "min_separation", "ticks"]
TRACKING_COLUMNS = ["pos_rmse", "vel_rmse", "gospa", "id_switches", "false_track_rate",
                    "missed_target_rate"]
"""Filled when the cell runs the tracker, empty otherwise (uav_observer.TrackingMetrics)."""
MAPPING_COLUMNS = ["map_coverage", "map_agreement", "true_density", "density",
                   "density_error", "critical_radius", "replans"]
"""Filled when the cell's drone maps (survey mode or mapping.enabled: the map's quality,
the density estimate, the r_ca last used, the global path's replans on the drone's map),
empty otherwise (compose.run.inprocess.EpisodeResult.mapping)."""
SOLVABLE_COLUMN = "solvable"
TERRAIN_COLUMN = "terrain_collision"
"""1 when the episode's collision was with static terrain (its event names the item)."""
"""1 or 0 when the cell's planner searches with the world's future (the oracle), else absent."""
TIMING_COLUMNS = ["planner_time_us", "observer_time_us"]
SWEEP_FILE = "sweep.json"
"""What the episodes in a folder were run with (base scenario, grid, layout): --resume
refuses another."""
EXECUTORS = ("local", "dask")


def parse_range(text: str) -> list[Any]:
    """``1-10`` -> 1..10, ``2,3,4`` -> [2, 3, 4], ``0.5`` -> [0.5]; values parsed as TOML."""
    match = _NUMBER_RANGE.fullmatch(text)
    if match:
        try:
            a, b = int(match[1]), int(match[2])
        except ValueError:
            raise ScenarioError(f"range {text.strip()!r}: expected integers like 1-10") from None
        if b < a:
            raise ScenarioError(f"range {text.strip()!r}: the end is before the start")
        return list(range(a, b + 1))
    values = [parse_value(part.strip()) for part in text.split(",") if part.strip()]
    if not values:
        raise ScenarioError(f"values {text!r}: expected e.g. 1-10, 2,3,4 or paper,straight")
    return values


@dataclass(frozen=True, slots=True)
class Grid:
    """Swept keys (dotted scenario fields) and their values, in CLI order."""

    axes: tuple[tuple[str, tuple[Any, ...]], ...]

    @property
    def keys(self) -> list[str]:
        return [k for k, _ in self.axes]

    def cells(self) -> Iterator[dict[str, Any]]:
        for values in itertools.product(*(v for _, v in self.axes)):
            yield dict(zip(self.keys, values, strict=True))


@dataclass(frozen=True, slots=True)
class SweepTask:
    """One episode of the sweep: a cell of the grid and a trial number."""

    index: int
    cell: tuple[tuple[str, Any], ...]
    trial: int
    seed: int

    def key(self) -> tuple[str, ...]:
        return (str(self.seed), *(str(v) for _, v in self.cell))


NOT_APPLICABLE = ""
"""A swept key's value in a cell whose planner does not have it (see :func:`applicable`)."""


def _params_of(name: str) -> set[str]:
    params = getattr(find_planner(name), "Params", None)
    return {f.name for f in dataclasses.fields(params)} if dataclasses.is_dataclass(
        params) else set()


def applicable(base: Scenario, cell: dict[str, Any], grid: Grid) -> dict[str, Any]:
    """``cell`` with each swept key its planner does not use set to ``NOT_APPLICABLE``: a
    ``planner.params.<key>`` its ``Params`` lacks but another planner of the grid has
    (r_ca for ``sampling`` beside ``paper``; a key no planner has stays, to be refused
    with its name), and the ``global_path.*`` keys for a planner that searches the world's
    future (the oracle plans on the world itself: compose.run.survey_run.build_planner).
    Such cells run once, so ``--set planner.name=paper,sampling
    --set planner.params.critical_radius=3,auto`` is one sweep of three planner variants."""
    names = {c.get("planner.name", base.planner.name) for c in grid.cells()}
    known = set().union(*(_params_of(n) for n in names))
    name = cell.get("planner.name", base.planner.name)
    fields = _params_of(name)
    solvable = Capability.SOLVABLE in capabilities_of(find_planner(name))
    out = dict(cell)
    for key in cell:
        param = key.split(".", 2)[2] if key.startswith("planner.params.") else None
        if ((param is not None and param in known and param not in fields)
                or (solvable and key.startswith("global_path."))):
            out[key] = NOT_APPLICABLE
    return out


def overrides_of(cell: dict[str, Any]) -> dict[str, Any]:
    """The cell's keys that apply (the rest keep the base scenario's value)."""
    return {k: v for k, v in cell.items() if v != NOT_APPLICABLE}


def tasks_of(base: Scenario, grid: Grid, trials: int) -> list[SweepTask]:
    """Every (cell, trial), checked against the scenario before any episode runs; a cell
    that differs from an earlier one only in keys its planner does not use is left out."""
    tasks: list[SweepTask] = []
    seen: set[tuple[tuple[str, str], ...]] = set()
    for each in grid.cells():
        cell = applicable(base, each, grid)
        if (ident := tuple((k, str(v)) for k, v in cell.items())) in seen:
            continue
        seen.add(ident)
        # fail fast on a bad key or value, a bad planner name or params, naming it
        scenario = with_overrides(base, overrides_of(cell))
        if is_fleet(scenario):
            check_planners(scenario)  # each robot's, named ugvs[i]
        else:
            make_planner(scenario, privileged=True)
        for trial in range(trials):
            tasks.append(SweepTask(len(tasks), tuple(cell.items()), trial, base.seed + trial))
    return tasks


def episode_scenario(base: Scenario, task: SweepTask, layout: float | None) -> Scenario:
    """The scenario of ``task``: its cell's overrides (and drawn leg) on ``base``, its seed.

    Built whole for every trial, never as a cached cell with the seed swapped in: a
    scenario may derive fields from its seed when it is built (random terrain draws its
    start and goal), which ``dataclasses.replace`` would skip."""
    placed = random_layout(base, task.seed, layout) if layout is not None else {}
    return with_overrides(base, {**overrides_of(dict(task.cell)), **placed, "seed": task.seed})


def episode_row(job: tuple[Scenario, SweepTask, float | None]
             ) -> tuple[SweepTask, dict[str, Any]]:
    base, task, layout = job
    scenario = episode_scenario(base, task, layout)
    if is_fleet(scenario):  # success = every UGV reached (compose.run.fleet_inprocess)
        return task, fleet_row(scenario)
    r = run_episode(scenario)
    row: dict[str, Any] = {"outcome": r.outcome, "time": round(r.time, 6),
                           "path_length": round(r.path_length, 6),
                           "min_separation": round(r.min_separation, 6), "ticks": r.ticks,
                           "planner_time_us": round(r.planner_time * 1e6, 2),
                           "observer_time_us": round(r.observer_time * 1e6, 2)}
    row.update({k: round(v, 6) for k, v in r.tracking.items()})
    row.update({k: round(v, 6) for k, v in r.mapping.items()})
    row.update(r.links)
    if r.solvable is not None:
        row[SOLVABLE_COLUMN] = int(r.solvable)
    if not scenario.terrain.empty:
        row[TERRAIN_COLUMN] = int(bool(r.terrain_id))
    return task, row


def _worker_signals() -> None:
    """A pool worker leaves Ctrl-C to the parent and dies on SIGTERM, whatever handler it
    inherited by fork: Pool.terminate() joins its workers, and a worker whose inherited
    handler only sets a flag would hang it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _read_done(path: Path, keys: Sequence[str]) -> dict[tuple[str, ...], dict[str, str]]:
    if not path.exists():
        return {}
    _drop_partial_line(path)
    with path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f)
                if r.get("outcome") in OUTCOMES and None not in r.values()]
    return {(row["seed"], *(row[k] for k in keys)): row for row in rows}


def _drop_partial_line(path: Path) -> None:
    """Cut a half-written last row (a crash mid-write) so appending starts on a new line."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


def run_sweep(base: Scenario, grid: Grid, trials: int, out: Path, workers: int,
              resume: bool = False,
              progress: Callable[[Iterable[Any], int, int], Iterable[Any]] | None = None,
              layout: float | None = None, executor: str = "local",
              scheduler: str | None = None) -> list[dict[str, str]]:
    """Run (or finish) a sweep into ``out``/episodes.csv; return the rows in grid order.

    ``layout``: draw each trial's start and goal at least this far apart
    (:mod:`compose.run.layout`) instead of the scenario's own leg. ``executor``: ``local``
    (processes on this machine) or ``dask`` (:mod:`compose.study.sweep_dask`, ``scheduler`` an
    address or None for a LocalCluster). Everything is checked before ``out`` is made."""
    if workers < 1:
        raise ScenarioError(f"workers: {workers} must be >= 1")
    if layout is not None and is_fleet(base):
        raise ScenarioError(f"--layout: {layout!r} draws one start and goal; a fleet "
                            "scenario gives each UGV its own")
    if executor not in EXECUTORS:
        raise ScenarioError(f"executor: {executor!r} is not one of {', '.join(EXECUTORS)}")
    episodes, timing = out / "episodes.csv", out / "timing.csv"
    tasks = tasks_of(base, grid, trials)
    identity = {"scenario": to_dict(base), "grid": [[k, list(v)] for k, v in grid.axes],
                "layout": layout}
    done = _read_done(episodes, grid.keys) if resume else {}
    if resume:
        _check_resumable(out, identity, done, {t.key() for t in tasks})
    if executor == "dask":
        from compose.study.sweep_dask import check_executor

        check_executor(scheduler)
    out.mkdir(parents=True, exist_ok=True)
    (out / SWEEP_FILE).write_text(json.dumps(identity, indent=1, default=str) + "\n")
    if not resume:
        for path in (episodes, timing):
            path.unlink(missing_ok=True)
    todo = [t for t in tasks if t.key() not in done]
    head = ["seed", "trial", *grid.keys]
    variants = [with_overrides(base, overrides_of(dict(t.cell))) for t in tasks
                if t.trial == 0]
    tracked = any(c.sensor.perception == "tracker" for c in variants)
    oracle = any(Capability.SOLVABLE in capabilities_of(find_planner(c.planner.name))
                 for c in variants)
    links = link_columns(variants)
    terrain = any(not c.terrain.empty for c in variants)
    mapped = any(mapping_on(c.uav.mode, c.mapping.enabled) for c in variants)
    columns = [*head, *RESULT_COLUMNS, *(TRACKING_COLUMNS if tracked else []),
               *(MAPPING_COLUMNS if mapped else []),
               *([SOLVABLE_COLUMN] if oracle else []), *([TERRAIN_COLUMN] if terrain else []),
               *links]
    if is_fleet(base):
        columns = [*head, *RESULT_COLUMNS, *fleet_columns(base), *links]
    results = _run_tasks((base, layout), todo, (workers, executor, scheduler),
                         (episodes, timing), (head, columns), progress, len(done))
    done.update(results)
    rows = [done[t.key()] for t in tasks if t.key() in done]
    _rewrite(episodes, rows)
    return rows


def _canonical(identity: Any) -> str | None:
    """A sweep's identity with its scenario rebuilt by today's loader: a folder started
    before a scenario field was added (stored without it) resumes when the field is at
    its default, and is refused as before when anything else differs."""
    if not isinstance(identity, dict):
        return None
    try:
        scenario = to_dict(from_dict(json.loads(json.dumps(identity.get("scenario")))))
    except (CosimError, TypeError, ValueError):
        return None
    return json.dumps({**identity, "scenario": scenario}, sort_keys=True, default=str)


def _check_resumable(out: Path, identity: dict[str, Any],
                     done: dict[tuple[str, ...], dict[str, str]], wanted: set[tuple[str, ...]]
                     ) -> None:
    """Refuse to resume into episodes of another sweep (they would be dropped or mixed)."""
    what = ("use the same arguments, --overwrite to replace them, or another --out")
    stored = out / SWEEP_FILE
    if stored.exists():
        try:
            before = json.loads(stored.read_text())
        except (OSError, ValueError):
            before = None
        same = before is not None and _canonical(before) == _canonical(identity)
        if not same:
            raise ScenarioError(f"--resume: {out} holds a sweep of another scenario, grid or "
                                f"layout; {what}")
    foreign = [k for k in done if k not in wanted]
    if foreign:
        raise ScenarioError(f"--resume: {len(foreign)} of the {len(done)} episodes in "
                            f"{out / 'episodes.csv'} are not in this grid; {what}")


def _run_tasks(base: tuple[Scenario, float | None], todo: list[SweepTask],
               how: tuple[int, str, str | None],
               paths: tuple[Path, Path],
               columns: tuple[list[str], list[str]],
               progress: Callable[[Iterable[Any], int, int], Iterable[Any]] | None,
               already: int) -> dict[tuple[str, ...], dict[str, str]]:
    results: dict[tuple[str, ...], dict[str, str]] = {}
    (episodes, timing), (head, fieldnames) = paths, columns
    with (episodes.open("a", newline="") as ef, timing.open("a", newline="") as tf):
        e_writer = csv.DictWriter(ef, fieldnames=fieldnames, restval="")
        if ef.tell() == 0:
            e_writer.writeheader()
        t_writer = csv.writer(tf)
        if tf.tell() == 0:
            t_writer.writerow([*head, *TIMING_COLUMNS])
        for task, row in execute(base, todo, how, progress, already):
            ident = [task.seed, task.trial, *(v for _, v in task.cell)]
            record: dict[str, Any] = dict.fromkeys(fieldnames, "")
            record.update(zip(head, ident, strict=True))
            record.update({k: v for k, v in row.items() if k not in TIMING_COLUMNS})
            # a perfect link in a linked sweep counts 0
            record.update({k: row.get(k, 0) for k in fieldnames if k.startswith("links_")})
            e_writer.writerow(record)
            t_writer.writerow([*ident, *(row[k] for k in TIMING_COLUMNS)])
            ef.flush()
            tf.flush()
            results[task.key()] = {k: str(v) for k, v in record.items()}
    return results


def execute(base: tuple[Scenario, float | None], todo: list[SweepTask],
             how: tuple[int, str, str | None],
             progress: Callable[[Iterable[Any], int, int], Iterable[Any]] | None,
             already: int) -> Iterator[tuple[SweepTask, dict[str, Any]]]:
    jobs = [(base[0], t, base[1]) for t in todo]
    workers, executor, scheduler = how
    if executor == "dask":
        from compose.study.sweep_dask import run_on_dask

        stream: Iterable[Any] = run_on_dask(episode_row, jobs, scheduler, workers)
        yield from (progress(stream, len(jobs), already) if progress else stream)
        return
    if workers <= 1:
        stream = map(episode_row, jobs)
        yield from (progress(stream, len(jobs), already) if progress else stream)
        return
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(workers, initializer=_worker_signals) as pool:
        stream = pool.imap_unordered(episode_row, jobs, chunksize=8)
        yield from (progress(stream, len(jobs), already) if progress else stream)


def _rewrite(path: Path, rows: list[dict[str, str]]) -> None:
    """Rewrite the episodes in grid order, atomically (a crash leaves the old file)."""
    if not rows:
        return
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(path)
