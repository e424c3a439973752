"""``cosim scenarios``: the built-in scenarios, one line each (and their gallery page)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from protocol.errors import ExitCode

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("scenarios", help="list the built-in scenarios",
                       description="List the scenarios shipped in compose/scenarios: name, "
                                   "file, purpose and the main settings.")
    p.add_argument("--gallery", metavar="DOCS",
                   help="also run each scenario's own seed in-process and write "
                        "DOCS/scenarios.md with a thumbnail each in DOCS/scenarios/")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from compose.record.gallery import builtin, write_gallery

    for entry in builtin():
        print(f"{entry.scenario.name:<14} {entry.path.name:<20} {entry.purpose}")
        print(f"{'':<14} {'':<20} {entry.facts()}")
    if args.gallery:
        print(f"wrote {write_gallery(Path(args.gallery))}")
    return ExitCode.SUCCESS
