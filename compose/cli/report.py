"""``cosim report``: a study folder's page (``index.md``) from its manifest and CSVs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from protocol.errors import CosimError, ExitCode

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "report", help="generate a results page from a study's manifest and CSVs",
        description="Render DIR/index.md from DIR/manifest.toml and the CSVs it names "
                    "(byte-identical on regeneration). DIR may also be a folder of study "
                    "folders (docs/results): then every study's page and the front page "
                    "listing them. Example: cosim report docs/results")
    p.add_argument("folder", metavar="DIR", help="a study folder, or a folder of them")
    p.add_argument("--out", metavar="OUT",
                   help="write the pages under OUT instead of in place (same layout)")
    p.add_argument("--check", action="store_true",
                   help="write nothing; fail (exit 2) naming the first page that is not "
                        "what its files generate")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from compose.study.report import report, stale_pages

    root = Path(args.folder)
    if args.check:
        stale = stale_pages(root)
        if stale:
            raise CosimError(f"{stale[0]}: out of date with its manifest and CSVs "
                             f"({len(stale)} page(s)); run `cosim report {root}`")
        print(f"{root}: every page is up to date")
        return ExitCode.SUCCESS
    for path in report(root, Path(args.out) if args.out else None):
        print(f"wrote {path}")
    return ExitCode.SUCCESS
