"""``cosim``: the one command in front of the co-simulation.

Each subcommand lives in its own module with ``add_parser(subparsers)`` and a handler.
This file knows only their names and one-line helps (:data:`COMMANDS`), so ``cosim
--help`` imports none of them; the module of the subcommand named on the command line
is imported to build its parser, and its handler loads the heavy machinery (scipy,
matplotlib, the episode runners) only when it runs. A
:class:`~protocol.errors.CosimError` becomes a one-line message, and so does Ctrl-C at
any moment, start-up included.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["COMMANDS", "build_parser", "command_of", "main"]

COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("compose.cli.run", "run one episode and print its outcome"),
    "sweep": ("compose.cli.sweep",
              "seeded Monte Carlo episodes over a parameter grid (Fig. 5)"),
    "tradeoff": ("compose.cli.tradeoff",
                 "success vs time to goal of one swept setting, from sweep summaries"),
    "tune": ("compose.cli.tune",
             "tune scenario fields with Optuna, then check on held-out seeds"),
    "up": ("compose.cli.up", "run a mission as separate processes over Zenoh"),
    "demo": ("compose.cli.up", "cosim up on the paper's scenario, with a plot"),
    "record": ("compose.cli.record", "record every message of a run to MCAP (+ .tlog)"),
    "replay": ("compose.cli.replay", "summarise (and draw) a recorded run"),
    "scenarios": ("compose.cli.scenarios", "list the built-in scenarios"),
    "planners": ("compose.cli.planners",
                 "list the planner plug-ins, their capabilities and params"),
    "certs": ("compose.cli.certs", "make the TLS certificates of a --secure run"),
    "compare": ("compose.cli.compare", "planners side by side from a sweep over planner.name"),
    "report": ("compose.cli.report", "generate a results page from a study's manifest and CSVs"),
}
"""Subcommand -> (module with ``add_parser``, the one-line help ``cosim --help`` shows)."""
LOG_LEVELS = ["DEBUG", "INFO", "WARNING", "ERROR"]
STOPPED_EARLY = 130
"""``ExitCode.STOPPED``, for a Ctrl-C that comes before ``protocol`` (numpy) is loaded."""
BROKEN_PIPE = 141
"""128 + SIGPIPE: the reader of stdout left (``cosim sweep ... | head``)."""


def command_of(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (the first word that is not cosim's own option)."""
    words = iter(argv)
    for word in words:
        if word == "--log-level":
            next(words, None)
        elif not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def build_parser(command: str | None = None, full: bool = False) -> argparse.ArgumentParser:
    """cosim's parser: ``command``'s subparser built by its module (all of them with
    ``full``), every other subcommand a stub that only carries its help line."""
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Zenoh-connected UAV-UGV co-simulation: a ground robot avoids moving "
                    "obstacles using tracks from a helper drone.")
    parser.add_argument("--log-level", dest="cli_log_level", default="WARNING",
                        choices=LOG_LEVELS,
                        help="logging threshold of cosim itself (default: %(default)s); "
                             "process subcommands have their own --log-level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    chosen = COMMANDS[command][0] if command in COMMANDS else None
    built: set[str] = set()
    for name, (module_name, help_line) in COMMANDS.items():
        if name in built:
            continue
        if full or module_name == chosen:
            before = set(sub.choices)
            importlib.import_module(module_name).add_parser(sub)
            built |= set(sub.choices) - before
        else:
            sub.add_parser(name, help=help_line)
            built.add(name)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args_list = sys.argv[1:] if argv is None else list(argv)
    command = command_of(args_list)
    try:
        parser = build_parser(command)
        args = parser.parse_args(args_list)
        from protocol.errors import CosimError, ExitCode, PeerUnavailable
    except KeyboardInterrupt:  # Ctrl-C while the subcommand's modules load
        print(f"cosim{' ' + command if command else ''}: interrupted", file=sys.stderr)
        return STOPPED_EARLY
    logging.basicConfig(level=args.cli_log_level,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        code: int = _dispatch(args)
        sys.stdout.flush()  # inside the try: a closed pipe surfaces here, not at exit
    except PeerUnavailable as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return ExitCode.PEER_UNAVAILABLE
    except CosimError as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except KeyboardInterrupt:
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return ExitCode.STOPPED
    except BrokenPipeError:  # e.g. `cosim sweep ... | head`: the reader left; 128 + SIGPIPE
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return BROKEN_PIPE
    except OSError as exc:  # a path that is a file, not a folder; no permission; ...
        where = f": {exc.filename}" if exc.filename else ""
        print(f"cosim {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    return code


def _dispatch(args: argparse.Namespace) -> int:
    handler: Any = args.handler
    result: int = handler(args)
    return result


if __name__ == "__main__":
    sys.exit(main())
