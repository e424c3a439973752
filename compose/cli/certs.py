"""``cosim certs DIR``: the CA and per-process certificates of a secured run."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from protocol.errors import CosimError, ExitCode
from protocol.shell.certs import LEAVES, make_certs

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("certs", help="make the TLS certificates of a --secure run",
                       description="Write ca.pem and <identity>.pem/.key for "
                                   f"{', '.join(LEAVES)} (and the router with --router) "
                                   "into DIR (EC P-256, valid 30 days, names localhost, "
                                   "127.0.0.1 and every --host). The "
                                   "common name of each certificate is the identity the ACL "
                                   "knows it by. Pass DIR to every process with --secure DIR.")
    p.add_argument("dir", help="folder to write (created if missing)")
    p.add_argument("--host", action="append", default=[], metavar="NAME",
                   help="another DNS name or IP address the processes connect to "
                        "(repeatable; for runs across hosts)")
    p.add_argument("--router", action=argparse.BooleanOptionalAction, default=False,
                   help="also the router's certificate, for a run through cosim-router "
                        "(only clients let it forward; a run without a router needs none)")
    p.add_argument("--force", action="store_true",
                   help="replace the CA already in DIR (every certificate made from it stops "
                        "working; default: refuse)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    return write_certs(Path(args.dir), hosts=tuple(args.host), router=args.router,
                       force=args.force)


def write_certs(folder: Path, hosts: tuple[str, ...] = (), router: bool = False,
                force: bool = False) -> int:
    """Make the run's certificates in ``folder``; refuse to replace a CA unless ``force``."""
    if (folder / "ca.pem").exists() and not force:
        raise CosimError(f"{folder}: holds a CA already (ca.pem); --force replaces it and "
                         "every certificate made from it")
    written = make_certs(folder, hosts=hosts, router=router)
    names = [*LEAVES, *(["router"] if router else [])]
    print(f"wrote {len(written)} files to {folder}: ca.pem and a certificate + key for "
          f"{', '.join(names)}")
    return ExitCode.SUCCESS
