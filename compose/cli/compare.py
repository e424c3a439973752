"""``cosim compare``: planners side by side from a finished sweep (compose.study.compare)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from protocol.errors import ExitCode

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("compare", help="planners side by side from a sweep over planner.name",
                       description="Rebuild compare.csv and compare.png of a finished sweep "
                                   "that swept planner.name, and print the table; with "
                                   "--from, first merge several sweeps of the same worlds "
                                   "(e.g. one per planner) into SWEEP_FOLDER.")
    p.add_argument("sweep", type=Path, metavar="SWEEP_FOLDER",
                   help="the --out folder of `cosim sweep` (holds episodes.csv), or with "
                        "--from the new folder the merge writes")
    p.add_argument("--from", dest="sources", type=Path, nargs="+", metavar="SWEEP",
                   help="sweep folders to merge first: a key one of them fixed "
                        "(planner.name, sensor.perception) becomes a column")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from compose.study.compare import rebuild  # matplotlib loads here

    print(rebuild(args.sweep, tuple(args.sources or ())))
    return ExitCode.SUCCESS
