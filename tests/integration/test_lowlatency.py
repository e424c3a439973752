"""Zenoh's lowlatency transport as the processes configure it (protocol.shell.session).

Four peers started at once, one listening and three connecting to it, learn of each
other by gossip and link pairwise. With both sides of a pair dialling at once (gossip's
default ``always``) the lowlatency transport lost the pair's link in about one mesh in
four; with only the greater Zenoh id dialling every peer sees every other's token.
"""

from __future__ import annotations

import subprocess
import sys
import time

import zenoh

from compose.run.launcher import free_port
from protocol.shell.session import TransportOptions, zenoh_config

PEER = """
import sys, time, zenoh
from protocol.shell.session import TransportOptions, zenoh_config
endpoint, name, listens = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
options = (TransportOptions(listen=(endpoint,), lowlatency=True) if listens
           else TransportOptions(connect=(endpoint,), lowlatency=True))
seen = set()
with zenoh.open(zenoh_config(options)) as s:
    s.liveliness().declare_subscriber("mesh/**", lambda smp: seen.add(str(smp.key_expr)),
                                      history=True)
    token = s.liveliness().declare_token("mesh/" + name)
    deadline = time.monotonic() + 5
    while len(seen) < 4 and time.monotonic() < deadline:
        time.sleep(0.01)
    print(len(seen), flush=True)
    time.sleep(1.0)  # stay while the others look
"""


def _mesh(endpoint: str) -> list[tuple[str, str]]:
    """Start the four peers on ``endpoint``; each one's output and errors (every peer
    waited for, whatever happens: a peer left running fails the next test)."""
    peers = [subprocess.Popen([sys.executable, "-c", PEER, endpoint, name,
                               "1" if name == "w" else "0"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name in ("w", "o", "p", "l")]
    try:
        return [p.communicate(timeout=60) for p in peers]
    finally:
        for p in peers:
            if p.poll() is None:
                p.kill()
                p.communicate()


def test_four_lowlatency_peers_started_at_once_all_see_each_other() -> None:
    for _ in range(6):
        for _attempt in range(3):  # a free port can be taken before the listener binds it
            ran = _mesh(f"tcp/127.0.0.1:{free_port()}")
            if "Address already in use" not in ran[0][1]:
                break
        seen = [int(out.split()[-1]) if out.split() else err for out, err in ran]
        assert seen == [4, 4, 4, 4]


def test_a_lowlatency_peer_and_a_default_peer_exchange_samples() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    for fast_listens in (True, False):
        got: list[bytes] = []
        listener = TransportOptions(listen=(endpoint,), lowlatency=fast_listens)
        dialler = TransportOptions(connect=(endpoint,), lowlatency=not fast_listens)
        with zenoh.open(zenoh_config(listener)) as a, zenoh.open(zenoh_config(dialler)) as b:
            a.declare_subscriber("mixed", lambda smp, into=got: into.append(smp.payload.to_bytes()))
            deadline = time.monotonic() + 10
            while len(got) < 3 and time.monotonic() < deadline:
                b.put("mixed", b"x")
                time.sleep(0.05)
        assert got[:3] == [b"x"] * 3
