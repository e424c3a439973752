"""The run's listen port: chosen free, and chosen again when another process took it first.

:func:`free_port` binds port 0 and closes the socket, so the port it returns is only free
*a moment ago*: between that and the listener (world_sim, or the router) binding it,
any process on the machine may take it. The listener then fails at once with the
system's "Address already in use" (its Zenoh session does not open) and says so in its
log; :func:`lost_port` tells that apart from any other end of the listener, and
:func:`retry_port_taken` runs the launch again on a new port (a port the caller named is
never replaced: that is one clear error).
"""

from __future__ import annotations

import functools
import socket
import subprocess
import sys
from collections.abc import Callable
from typing import ParamSpec, TypeVar

from protocol.errors import CosimError

__all__ = ["ADDRESS_IN_USE", "BIND_ATTEMPTS", "PortTaken", "free_port", "lost_port",
           "retry_port_taken"]

ADDRESS_IN_USE = "Address already in use"
"""What a listener's log says when its port was taken (the OS's EADDRINUSE text, in
Zenoh's error)."""
BIND_ATTEMPTS = 5
"""Launches tried, each on a newly chosen port, before the race is reported."""

P = ParamSpec("P")
R = TypeVar("R")


class PortTaken(CosimError):
    """The chosen port was taken before the run's listener bound it: choose again."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (see the module: it may be
    taken before it is bound; :func:`retry_port_taken` covers that)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def lost_port(popen: subprocess.Popen[bytes], log: Callable[[], str]) -> bool:
    """Whether the run's listener exited because its port was taken (its error line is
    logged at every log level)."""
    return popen.poll() is not None and popen.returncode != 0 and ADDRESS_IN_USE in log()


def retry_port_taken(launch: Callable[P, R]) -> Callable[P, R]:
    """``launch`` again (it chooses a new port) each time it raises :class:`PortTaken`,
    up to BIND_ATTEMPTS times in all."""
    @functools.wraps(launch)
    def again(*args: P.args, **kwargs: P.kwargs) -> R:
        for _ in range(BIND_ATTEMPTS - 1):
            try:
                return launch(*args, **kwargs)
            except PortTaken as exc:
                print(f"{exc}: choosing another port", file=sys.stderr, flush=True)
        return launch(*args, **kwargs)
    return again
