"""``cosim tradeoff``: success against time to goal for one swept setting (a study's plot)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from protocol.errors import CosimError, ExitCode

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "tradeoff", help="success vs time to goal of one swept setting, from sweep summaries",
        description="Average sweep summaries (OUT/summary.csv of cosim sweep) per value of "
                    "one swept key, over all other keys (each cell weighs the same), print "
                    "success and time to goal as a table and draw them. Example: cosim "
                    "tradeoff tune/summary.csv held-out/summary.csv --label tuning,held-out "
                    "--vary planner.params.safe_zone_distance "
                    "--series planner.params.hold_targets "
                    "--plot tradeoff.png")
    p.add_argument("summaries", nargs="+", metavar="SUMMARY", help="summary.csv files")
    p.add_argument("--vary", required=True, metavar="KEY", help="the swept key on the x axis")
    p.add_argument("--series", metavar="KEY", help="a swept key drawn as separate lines")
    p.add_argument("--label", metavar="A,B", help="one label per summary file "
                                                 "(default: the folder names)")
    p.add_argument("--plot", metavar="PNG", help="write the three-panel figure here")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from compose.study.tradeoff import format_tradeoff, plot_tradeoff, read_summary, tradeoff

    paths = [Path(s) for s in args.summaries]
    labels = args.label.split(",") if args.label else [p.parent.name for p in paths]
    if len(labels) != len(paths):
        raise CosimError(f"--label {args.label!r}: {len(labels)} labels for {len(paths)} "
                         "summary files")
    labelled = [(label, tradeoff(read_summary(p), args.vary, args.series))
                for label, p in zip(labels, paths, strict=True)]
    print(format_tradeoff(labelled, args.vary, args.series))
    if args.plot:
        print(f"plot written to {plot_tradeoff(Path(args.plot), labelled, args.vary, args.series)}")
    return ExitCode.SUCCESS
