"""Several sweeps' summaries as one table and one figure, each labelled by what it fixed.

A comparison is often cheaper run as separate sweeps (one planner at a time, one robot
model at a time, a cell re-run at more trials) than as one grid, and its page still
wants one table and one figure. Each source is ``summary.csv`` of a finished
``cosim sweep`` and the value of a key that sweep fixed (``planner.name=paper``); the
joined rows carry that key as their first column, so a study's ``[[tables]]`` can pivot
on it, and the figure is the sweep figure of the joined rows (one line per value).
Unlike compose.study.sweep_merge, which merges episodes of the same worlds, this joins
summaries: the sources may differ in seeds or trials, which the ``n`` column shows.

    python -m compose.study.summary_join out.csv --figure out.png \\
        results/a/summary.csv:planner.name=paper results/b/summary.csv:planner.name=sampling
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from pathlib import Path

from protocol.errors import ExitCode, ScenarioError

__all__ = ["join_summaries", "main", "parse_source"]


def parse_source(text: str) -> tuple[Path, str, str]:
    """``PATH:KEY=VALUE`` -> (path, key, value); ScenarioError (one line) otherwise."""
    path, sep, label = text.rpartition(":")
    key, eq, value = label.partition("=")
    if not sep or not eq or not path or not key:
        raise ScenarioError(f"source {text!r}: expected SUMMARY.csv:KEY=VALUE, e.g. "
                            "results/a/summary.csv:planner.name=paper")
    return Path(path), key, value


def _read(path: Path) -> list[dict[str, str]]:
    try:
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ScenarioError(f"{path}: {exc.strerror or exc}") from None
    if not rows or "success" not in rows[0]:
        raise ScenarioError(f"{path}: not a sweep summary (no rows with a success column)")
    return rows


def join_summaries(sources: Sequence[tuple[Path, str, str]],
                   ) -> tuple[list[str], list[dict[str, str]]]:
    """The header and rows of the joined table: every source's rows in order, each with
    its label key first. The sources must name one key and share one set of columns."""
    keys = {key for _, key, _ in sources}
    if len(keys) != 1:
        raise ScenarioError(f"sources label different keys {sorted(keys)}: one key, "
                            "one value per source")
    key = keys.pop()
    header: list[str] | None = None
    joined: list[dict[str, str]] = []
    for path, _, value in sources:
        rows = _read(path)
        if key in rows[0]:
            raise ScenarioError(f"{path}: {key} is already a column (the sweep swept it)")
        columns = list(rows[0])
        if header is not None and columns != header[1:]:
            raise ScenarioError(f"{path}: its columns differ from the first source's "
                                f"({columns} vs {header[1:]})")
        header = header or [key, *columns]
        joined += [{key: value, **row} for row in rows]
    assert header is not None  # sources is not empty (argparse: nargs="+")
    return header, joined


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m compose.study.summary_join",
                                description="Join sweep summaries into one CSV (and figure), "
                                            "each labelled by the key=value its sweep fixed.")
    p.add_argument("out", type=Path, help="the joined CSV to write")
    p.add_argument("sources", nargs="+", metavar="SUMMARY.csv:KEY=VALUE",
                   help="a sweep's summary.csv and the value of the key it fixed")
    p.add_argument("--figure", type=Path, help="also draw the joined sweep figure (PNG)")
    p.add_argument("--title", default="", help="the figure's title")
    args = p.parse_args(argv)
    try:
        header, rows = join_summaries([parse_source(s) for s in args.sources])
    except ScenarioError as exc:
        print(f"summary_join: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    with args.out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=header, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    if args.figure:
        from compose.study.sweep_figure import plot_sweep  # matplotlib loads here

        cell_keys = header[:header.index("n")]
        plot_sweep(args.figure, rows, cell_keys, title=args.title)
    print(f"wrote {args.out}" + (f" and {args.figure}" if args.figure else ""))
    return ExitCode.SUCCESS


if __name__ == "__main__":
    sys.exit(main())
