"""``cosim``: the one command in front of the co-simulation.

Each subcommand lives in its own module with ``add_parser(subparsers)``; this file only
assembles them and turns :class:`~protocol.errors.CosimError` into a one-line message.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence

from compose import (
    cmd_certs,
    cmd_record,
    cmd_replay,
    cmd_run,
    cmd_scenarios,
    cmd_sweep,
    cmd_tradeoff,
    cmd_tune,
    cmd_up,
)
from protocol.errors import CosimError, PeerUnavailable

__all__ = ["build_parser", "main"]

SUBCOMMANDS = (cmd_run, cmd_sweep, cmd_tradeoff, cmd_tune, cmd_up, cmd_record, cmd_replay,
               cmd_scenarios, cmd_certs)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Zenoh-connected UAV-UGV co-simulation: a ground robot avoids moving "
                    "obstacles using tracks from a helper drone.")
    parser.add_argument("--log-level", dest="cli_log_level", default="WARNING",
                        choices=["DEBUG", "INFO", "WARNING", "ERROR"],
                        help="logging threshold of cosim itself (default: %(default)s); "
                             "process subcommands have their own --log-level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in SUBCOMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.cli_log_level,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        code: int = args.handler(args)
        sys.stdout.flush()  # inside the try: a closed pipe surfaces here, not at exit
    except PeerUnavailable as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return 5
    except CosimError as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `cosim sweep ... | head`: the reader left; 128 + SIGPIPE
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # a path that is a file, not a folder; no permission; ...
        where = f": {exc.filename}" if exc.filename else ""
        print(f"cosim {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())
