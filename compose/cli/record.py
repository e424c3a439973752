"""``cosim record``: the recorder process (compose.record.recorder) as a subcommand."""

from __future__ import annotations

from typing import Any

from compose.record import recorder

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("record", help="record every message of a run to MCAP (+ .tlog)",
                       description="Join run --run over Zenoh and write every message on "
                                   "cosim/<run>/** to an MCAP file (one channel per key), "
                                   "the MAVLink streams also to a .tlog. Stops on SIGINT or "
                                   "SIGTERM, closing both files.")
    recorder.add_arguments(p)
    p.set_defaults(handler=recorder.run)
