"""Unix domain sockets between the processes of one run on one host.

Every process ``cosim up`` starts runs on this host, so their Zenoh links need not be
TCP: a Unix domain socket carries the same link (the same Zenoh transport, lowlatency
or default) without TCP's segments, acknowledgements and timers, which on loopback the
sender's CPU pays for each receiver. In lockstep, where the stack's processes share one
CPU, that is CPU taken from every frame (docs/performance.md). Each process listens on a
socket of its own in a fresh folder; world_sim also keeps its TCP port, so a viewer, a
recorder or a tool started by hand joins with ``--connect tcp/127.0.0.1:PORT`` as before
(and reaches the others through their sockets: they are on its host).

TLS has no Unix-socket form in Zenoh, and a router run is the client/router topology a
user chose on purpose: both keep TCP. ``auto`` is Unix sockets otherwise, on a POSIX host.
"""

from __future__ import annotations

import os
import shutil
import socket
import tempfile
from pathlib import Path
from typing import Literal

__all__ = ["SOCKET_CHOICES", "SocketDir", "SocketKind", "unix_sockets"]

SocketKind = Literal["auto", "unix", "tcp"]
SOCKET_CHOICES: tuple[SocketKind, ...] = ("auto", "unix", "tcp")
PATH_MAX = 100
"""Longest socket path used (Linux allows 107 bytes, macOS 103)."""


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
    """A fresh folder for one run's sockets (short: a socket path has a length limit),
    removed with :meth:`remove`."""

    def __init__(self) -> None:
        base = "/tmp" if os.path.isdir("/tmp") else None  # TMPDIR may be long (macOS)
        self.path = Path(tempfile.mkdtemp(prefix="cosim-zs-", dir=base))

    def endpoint(self, name: str) -> str:
        """The Zenoh locator of process ``name``'s socket."""
        path = str(self.path / f"{name}.sock")
        if len(path) > PATH_MAX:
            raise ValueError(f"socket path {path!r} is longer than {PATH_MAX} bytes")
        return f"unixsock-stream/{path}"

    def remove(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)
