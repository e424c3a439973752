"""A Zenoh router in a Python process, for multi-host setups (no zenohd binary needed).

``python -m compose.run.router --listen tcp/0.0.0.0:7447``; the processes then join with
``--zenoh-mode client --connect tcp/HOST:7447`` (a fleet's hosts with ``cosim up FLEET
--connect tcp/HOST:7447 --only PARTS``, docs/guide/fleet.md).

With ``--secure DIR`` every link is TLS with mutual authentication and the router checks
each client's puts on its ingress against the run's ACL (protocol.shell.session.
access_control), built from the certificates in DIR: a fleet's folder holds one per
vehicle process, so each may put only its own vehicle's keys. Its certificate must name
the address the clients dial (``cosim certs --host``).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from protocol.errors import CosimError, ExitCode
from protocol.shell.process import (
    die_with_parent,
    install_stop_handlers,
    open_session,
    setup_logging,
)
from protocol.shell.session import COMMANDERS, TransportOptions

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="cosim-router", description=__doc__.splitlines()[0])
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="listen endpoint, repeatable (default: tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-config", metavar="JSON5", help="a router config file instead")
    p.add_argument("--secure", metavar="DIR",
                   help="TLS with mutual auth + the run's ACL (a fleet's per-vehicle one when "
                        "DIR holds its vehicles' certificates), certificate 'router' from DIR")
    p.add_argument("--commander", default=COMMANDERS[0], choices=COMMANDERS,
                   help="the identity the ACL lets put ugv/mavlink/command (default: "
                        "%(default)s)")
    p.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    args = p.parse_args(argv)
    log = setup_logging("router", args.log_level)
    stop = install_stop_handlers()
    die_with_parent()
    listen = tuple(args.listen or ["tcp/127.0.0.1:7447"])
    try:
        session = open_session(TransportOptions(args.zenoh_config, "router", listen, (),
                                                args.secure, "router",
                                                commander=args.commander))
    except CosimError as exc:
        log.error("%s", exc)
        return ExitCode.BAD_INPUT
    with session:
        log.info("router %s listening on %s", session.info.zid(), list(listen))
        stop.wait()
    return ExitCode.SUCCESS


if __name__ == "__main__":
    raise SystemExit(main())
