"""The static map world_sim serves on ``world/terrain``, fetched by whoever needs it.

The planner plans on it in "true map" mode; the drone's observer reads it only to
simulate what its detector reports while it surveys (protocol.terrain.TerrainMap).
"""

from __future__ import annotations

import threading
import time

import zenoh

from protocol.codec import decode
from protocol.errors import DecodeError, PeerUnavailable, ScenarioError
from protocol.keys import RunKeys
from protocol.terrain import TerrainMap

__all__ = ["fetch_terrain"]


def fetch_terrain(session: zenoh.Session, keys: RunKeys, stop: threading.Event,
                  timeout: float = 30.0) -> TerrainMap:
    """Ask ``world/terrain`` until it answers (or ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while not stop.is_set() and time.monotonic() < deadline:
        for reply in session.get(keys.world_terrain, timeout=1.0):
            if reply.ok is None:
                continue
            try:
                return decode(reply.ok.payload.to_bytes(), TerrainMap)
            except DecodeError as exc:
                raise ScenarioError(f"{keys.world_terrain}: unreadable reply: {exc}") from None
        stop.wait(0.2)
    raise PeerUnavailable(f"no terrain map on {keys.world_terrain} after {timeout:.0f} s")
