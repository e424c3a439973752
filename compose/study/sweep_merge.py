"""Several sweeps of the same worlds as one, so planners run apart can be compared.

A 1,000-trial comparison is cheaper run planner by planner (or on several machines) than
as one grid, and a planner added later should not force the others to run again. Each
source folder holds a finished ``cosim sweep`` (``sweep.json``, ``episodes.csv``,
``timing.csv``). A key a source fixed rather than swept (``planner.name``,
``sensor.perception``, ...) becomes a column with the value its ``sweep.json`` scenario
holds, so the merged rows look as if one sweep had swept it; so does a planner input
(``PLANNER_INPUTS``: the map the global path is planned on) the sources fix
differently. The sources must agree on everything else in the scenario (the same seed,
map, robot and obstacles: the same worlds), or the merge refuses and names the first
key that differs.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from protocol.errors import ScenarioError

__all__ = ["ALWAYS_KEYS", "PLANNER_INPUTS", "merge_sweeps", "read_rows", "swept_keys"]

ALWAYS_KEYS = ("sensor.perception", "planner.name")
"""Columns every merged sweep has, swept or not (compose/study/compare.py groups by them)."""
_MAY_DIFFER = ("name", "planner.name", "planner.params")
"""The scenario's label and what belongs to the planner under comparison."""
PLANNER_INPUTS = ("global_path.map",)
"""Keys that choose what the planner is given, not the worlds: sources may fix them
differently, and a key that differs becomes a column."""


def merge_sweeps(sources: Sequence[Path], out: Path) -> list[str]:
    """Write ``out/episodes.csv`` and ``out/timing.csv`` from ``sources``; the key columns."""
    if len(sources) < 2:
        raise ScenarioError("--from: give at least two sweep folders to merge")
    loaded = [_load(src) for src in sources]
    keys = list(dict.fromkeys(k for *_, swept in loaded for k in swept))
    keys += [k for k in ALWAYS_KEYS if k not in keys]
    flat = [_flatten(scenario) for scenario, _ in loaded]
    keys += [k for k in PLANNER_INPUTS
             if k not in keys and len({repr(f.get(k)) for f in flat}) > 1]
    for other, src in zip(flat[1:], sources[1:], strict=True):
        _check_same_worlds(flat[0], other, keys, sources[0], src)
    for name in ("episodes.csv", "timing.csv"):
        tables = [(scenario, read_rows(src / name)) for (scenario, *_), src in
                  zip(loaded, sources, strict=True)]
        _write(out / name, keys, tables)
    return keys


def swept_keys(episodes: Path) -> list[str]:
    """The key columns of a sweep's ``episodes.csv`` (between trial and outcome)."""
    try:
        with episodes.open(newline="") as f:
            header = next(csv.reader(f))
    except (OSError, StopIteration) as exc:
        raise ScenarioError(f"{episodes}: {exc or 'empty file'}") from exc
    if "outcome" not in header:
        raise ScenarioError(f"{episodes}: no outcome column, not a sweep's episodes.csv")
    return header[2:header.index("outcome")]


def _load(src: Path) -> tuple[dict[str, Any], list[str]]:
    try:
        meta = json.loads((src / "sweep.json").read_text())
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"--from {src}: not a finished sweep folder ({exc})") from exc
    try:
        keys = swept_keys(src / "episodes.csv")
    except ScenarioError as exc:
        raise ScenarioError(f"--from {exc}") from exc
    # the random layout's distance is part of the worlds: compared with the scenario
    return {**meta["scenario"], "--random-layout": meta.get("layout")}, keys


def _flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict) and path != "planner.params":
            out.update(_flatten(value, f"{path}."))
        else:
            out[path] = value
    return out


def _check_same_worlds(a: dict[str, Any], b: dict[str, Any], keys: Sequence[str],
                       src_a: Path, src_b: Path) -> None:
    skip = {*keys, *_MAY_DIFFER}
    for key in sorted(set(a) | set(b)):
        if key not in skip and a.get(key) != b.get(key):
            raise ScenarioError(f"--from: {src_a} and {src_b} differ in {key} "
                                f"({a.get(key)!r} vs {b.get(key)!r}): not the same worlds")


def read_rows(path: Path) -> list[dict[str, str]]:
    """A sweep CSV (episodes.csv, timing.csv) as rows of strings."""
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _write(path: Path, keys: Sequence[str],
           tables: Sequence[tuple[dict[str, Any], list[dict[str, str]]]]) -> None:
    rest = list(dict.fromkeys(c for _, rows in tables for row in rows[:1] for c in row
                              if c not in ("seed", "trial", *keys)))
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, ["seed", "trial", *keys, *rest], restval="")
        writer.writeheader()
        for scenario, rows in tables:
            flat = _flatten(scenario)
            for row in rows:
                writer.writerow({**{k: _cell(flat.get(k)) for k in keys}, **row})


def _cell(value: Any) -> str:
    # the spelling a sweep writes for a swept value: the csv module's str()
    return "" if value is None else str(value)
