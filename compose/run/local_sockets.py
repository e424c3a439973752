"""Unix domain sockets between the processes of one run on one host.

Every process ``cosim up`` starts runs on this host, so their Zenoh links need not be
TCP: a Unix domain socket carries the same link (the same Zenoh transport, lowlatency
or default) without TCP's segments, acknowledgements and timers, which on loopback the
sender's CPU pays for each receiver. In lockstep, where the stack's processes share one
CPU, that is CPU taken from every frame (docs/performance.md). Each process listens on a
socket of its own in a fresh folder; world_sim also keeps its TCP port, so a viewer, a
recorder or a tool started by hand joins with ``--connect tcp/127.0.0.1:PORT`` as before,
and reaches the others through their sockets: it must run on this host as the same user
with the same temporary folder (not in another container or under a private /tmp);
otherwise run with ``--sockets tcp``.

TLS has no Unix-socket form in Zenoh, and a router run is the client/router topology a
user chose on purpose: both keep TCP. ``auto`` is Unix sockets otherwise, on a POSIX host.
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
import tempfile
from pathlib import Path
from typing import Literal

__all__ = ["SOCKET_CHOICES", "SocketDir", "SocketKind", "unix_sockets"]

SocketKind = Literal["auto", "unix", "tcp"]
SOCKET_CHOICES: tuple[SocketKind, ...] = ("auto", "unix", "tcp")
PATH_MAX = 107 if sys.platform.startswith("linux") else 103
"""Longest socket path (bytes) the host takes."""


def unix_sockets(kind: SocketKind, secure: bool, router: bool) -> bool:
    """Whether a run's processes talk over Unix domain sockets: ``unix`` or ``tcp`` as
    asked (``unix`` with TLS or a router is refused), ``auto`` where they can."""
    if kind not in SOCKET_CHOICES:
        raise ValueError(f"socket kind {kind!r} is not one of {', '.join(SOCKET_CHOICES)}")
    possible = hasattr(socket, "AF_UNIX") and os.name == "posix"
    if kind == "unix":
        why = ("TLS (--secure) runs over TCP" if secure else
               "a router run joins its clients over TCP" if router else
               None if possible else "this host has no Unix domain sockets")
        if why is not None:
            raise ValueError(f"unix sockets: {why}")
        return True
    return kind == "auto" and possible and not secure and not router


class SocketDir:
    """A fresh folder for run ``run``'s sockets, mode 0700, removed with :meth:`remove`:
    in the temporary directory, or in /tmp when that path would be too long for a socket
    (macOS's TMPDIR is)."""

    def __init__(self, run: str = "run") -> None:
        prefix = f"cosim-{run[:12]}-"
        base = tempfile.gettempdir()
        if len(base) + len(prefix) + len("/xxxxxxxx/uav_observer.sock") > PATH_MAX:
            base = "/tmp"
        self.path = Path(tempfile.mkdtemp(prefix=prefix, dir=base))

    def endpoint(self, name: str) -> str:
        """The Zenoh locator of process ``name``'s socket."""
        path = str(self.path / f"{name}.sock")
        if len(path) > PATH_MAX:
            raise ValueError(f"socket path {path!r} is longer than {PATH_MAX} bytes")
        return f"unixsock-stream/{path}"

    def remove(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)
