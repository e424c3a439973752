"""The MAVLink signing key on disk: ``--mavlink-key FILE``.

The key never goes on a command line (``ps`` shows those to every user): ``cosim up``
writes a fresh one per run into the run's log folder, readable by its owner only, hands
its path to world_sim and the planner, and removes it when the run ends. A file holds
the 32 bytes raw or as 64 hexadecimal digits (what ``cosim up`` writes, so it can be
pasted into a ground station that takes a hex key). A file that others may read is
refused: a key everybody on the host can read protects nothing.
"""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path

from protocol.signing import KEY_BYTES

__all__ = ["new_key_file", "read_key"]


def new_key_file(path: Path) -> Path:
    """Write a fresh random key to ``path`` (mode 0600, hex) and return the path."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as out:
        out.write(secrets.token_bytes(KEY_BYTES).hex() + "\n")
    return path


def read_key(text: str) -> bytes:
    """The key in file ``text``; ValueError (one line naming the file and why) otherwise."""
    path = Path(text)
    try:
        mode = path.stat().st_mode
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{text}: {exc.strerror or exc}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ValueError(f"{text}: mode {stat.S_IMODE(mode):04o} lets others read the key "
                         f"(chmod 600 {text})")
    if len(data) == KEY_BYTES:
        return data
    try:
        key = bytes.fromhex(data.decode("ascii").strip())
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != KEY_BYTES:
        raise ValueError(f"{text}: expected {KEY_BYTES} bytes or {2 * KEY_BYTES} hex digits, "
                         f"got {len(data)} bytes that are neither")
    return key
