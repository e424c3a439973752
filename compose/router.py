"""A Zenoh router in a Python process, for multi-host setups (no zenohd binary needed).

``python -m compose.router --listen tcp/0.0.0.0:7447``; the processes then join with
``--zenoh-mode client --connect tcp/HOST:7447``.
"""

from __future__ import annotations

import argparse
import json
import logging
from collections.abc import Sequence

import zenoh

from protocol.shell import install_stop_handlers, setup_logging

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="cosim-router", description=__doc__.splitlines()[0])
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="listen endpoint, repeatable (default: tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-config", metavar="JSON5", help="a router config file instead")
    p.add_argument("--log-level", default="INFO")
    args = p.parse_args(argv)
    log = setup_logging("router", args.log_level)
    stop = install_stop_handlers()
    if args.zenoh_config:
        conf = zenoh.Config.from_file(args.zenoh_config)
    else:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"router"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints",
                          json.dumps(args.listen or ["tcp/127.0.0.1:7447"]))
        conf.insert_json5("transport/link/tx/lease", "1000")
    with zenoh.open(conf) as session:
        log.info("router %s listening on %s", session.info.zid(), args.listen)
        stop.wait()
    logging.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
