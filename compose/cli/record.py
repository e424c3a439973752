"""``cosim record``: the recorder process (compose.record.recorder) as a subcommand."""

from __future__ import annotations

import argparse
import logging
from typing import Any

from compose.record import recorder

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("record", help="record every message of a run to MCAP (+ .tlog)",
                       description="Join run --run over Zenoh and write every message on "
                                   "cosim/<run>/** to an MCAP file (one channel per key), "
                                   "the MAVLink streams also to a .tlog. Stops on SIGINT or "
                                   "SIGTERM, closing both files. At the default --log-level "
                                   "(INFO) it says when it starts recording and, at the end, "
                                   "how many messages and frames it wrote.")
    recorder.add_arguments(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """The recorder under cosim's logging: its own --log-level, not cosim's --log-level."""
    logging.getLogger(recorder.__name__).setLevel(args.log_level)
    return recorder.run(args)
