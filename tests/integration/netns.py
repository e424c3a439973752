"""Hosts for the multi-host integration tests: network namespaces on a bridge.

Each host is a network namespace with a veth pair into a bridge in the root namespace,
which holds the subnet's first address (``SUBNET.1``: where a router in the root
namespace listens, reachable from every host). The tests make them, run their
processes in them with ``ip netns exec`` and remove them; where ``ip netns`` is not
permitted (not root, no iproute2, a sandbox) they skip with the reason.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TAG = f"c{os.getpid() % 100000}"
"""Prefix of this test process's namespaces and links: two runs at once do not meet."""
SUBNET = f"10.{200 + os.getpid() % 50}.{os.getpid() % 250}"
"""The hosts' /24, private to this machine (the bridge exists only here)."""
GATEWAY = f"{SUBNET}.1"
"""The bridge's own address, in the root namespace."""


def ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


def must(*args: str) -> None:
    done = ip(*args)
    assert done.returncode == 0, f"ip {' '.join(args)}: {done.stderr.strip()}"


def skip_reason() -> str | None:
    """Why namespaces cannot be made here, or None when they can."""
    if not sys.platform.startswith("linux") or shutil.which("ip") is None:
        return "needs Linux with iproute2 (ip netns)"
    probe = f"{TAG}probe"
    made = ip("netns", "add", probe)
    if made.returncode != 0:
        return f"ip netns is not permitted here: {made.stderr.strip()}"
    ip("netns", "delete", probe)
    return None


@contextmanager
def hosts(names: Sequence[str], tag: str = TAG) -> Iterator[dict[str, str]]:
    """One namespace per name (its address ``SUBNET.10+i``) on a bridge whose address is
    :data:`GATEWAY`; skips the test where namespaces cannot be made. Yields name -> the
    namespace; removes them all afterwards."""
    reason = skip_reason()
    if reason:
        pytest.skip(reason)
    bridge = f"{tag}br"
    spaces = {name: f"{tag}{i}" for i, name in enumerate(names)}
    try:
        must("link", "add", bridge, "type", "bridge")
        must("addr", "add", f"{GATEWAY}/24", "dev", bridge)
        must("link", "set", bridge, "up")
        for i, ns in enumerate(spaces.values()):
            outer, inner = f"{ns}a", f"{ns}b"
            must("netns", "add", ns)
            must("link", "add", outer, "type", "veth", "peer", "name", inner)
            must("link", "set", inner, "netns", ns)
            must("link", "set", outer, "master", bridge, "up")
            must("-n", ns, "addr", "add", f"{SUBNET}.{10 + i}/24", "dev", inner)
            must("-n", ns, "link", "set", inner, "up")
            must("-n", ns, "link", "set", "lo", "up")
        yield spaces
    finally:
        for ns in spaces.values():
            ip("netns", "delete", ns)  # takes its veth pair with it
        ip("link", "delete", bridge)


def start(argv: Sequence[str], log: Path, ns: str | None = None) -> subprocess.Popen[bytes]:
    """``python ARGV`` in namespace ``ns`` (the root one without), its output to ``log``."""
    prefix = ["ip", "netns", "exec", ns] if ns else []
    with log.open("wb") as f:
        return subprocess.Popen([*prefix, sys.executable, *argv], cwd=ROOT,
                                stdin=subprocess.DEVNULL, stdout=f, stderr=subprocess.STDOUT,
                                start_new_session=True)


def dump_logs(folder: Path) -> None:
    """Print every ``*.log`` under ``folder``: what a failed multi-host test shows."""
    for log in sorted(folder.rglob("*.log")):
        print(f"===== {log.relative_to(folder)}\n{log.read_text(errors='replace')}")
