"""What the launcher keeps of a long run: every frame's truth, compactly, and a thinned
set of track lists, so its memory stays flat whatever the run's length.

The raw payloads cost about 33 KB a frame at 100 obstacles (truth and track list), which
over a long realtime run is what the launcher's memory grew by. The plot and the
equivalence checks need every frame's truth (the UGV's and every obstacle's state): it
is kept with the obstacles as one float array a frame, and read back as the very objects
that arrived (floats and ids round-trip exactly). The track lists only feed the plot's
dots and ellipses: at most ``limit`` are kept, evenly spread over the run (when full,
every other one goes and only every ``stride``-th new one is kept).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.messages import ObstacleTruth, TrackList, VehicleState, WorldTruth

__all__ = ["TRACK_LISTS_KEPT", "ThinnedPayloads", "TruthFrames"]

TRACK_LISTS_KEPT = 128
"""Track lists a run keeps at most (the plot draws ellipses of about 15 of them)."""
OBSTACLE_FIELDS = 6
"""id, x, y, vx, vy, radius: an obstacle's row."""

Head = tuple[int, float, int, VehicleState, VehicleState, int, int]
"""tick, t, stamp_ns, ugv, uav, waypoint_index, schema_version."""


class TruthFrames:
    """Every frame's :class:`WorldTruth`, obstacles as a float64 array each."""

    def __init__(self) -> None:
        self._heads: list[Head] = []
        self._obstacles: list[np.ndarray] = []

    def append(self, truth: WorldTruth) -> None:
        self._heads.append((truth.tick, truth.t, truth.stamp_ns, truth.ugv, truth.uav,
                            truth.waypoint_index, truth.schema_version))
        rows = [(o.id, o.x, o.y, o.vx, o.vy, o.radius) for o in truth.obstacles]
        self._obstacles.append(np.array(rows, dtype=np.float64).reshape(-1, OBSTACLE_FIELDS))

    def __len__(self) -> int:
        return len(self._heads)

    def __iter__(self) -> Iterator[WorldTruth]:
        return (self.frame(i) for i in range(len(self)))

    def frame(self, index: int) -> WorldTruth:
        """Frame ``index`` (negative counts from the end) as it arrived."""
        tick, t, stamp, ugv, uav, waypoint, schema = self._heads[index]
        obstacles = tuple(ObstacleTruth(int(r[0]), r[1], r[2], r[3], r[4], r[5])
                          for r in self._obstacles[index].tolist())
        return WorldTruth(tick=tick, t=t, stamp_ns=stamp, obstacles=obstacles, ugv=ugv,
                          uav=uav, waypoint_index=waypoint, schema_version=schema)


class ThinnedPayloads:
    """At most ``limit`` raw track-list payloads, evenly spread over the run."""

    def __init__(self, limit: int = TRACK_LISTS_KEPT) -> None:
        self.limit = max(2, limit)
        self.stride = 1
        """Every how many arrivals one is kept (doubles each time the store fills)."""
        self.seen = 0
        self._kept: list[bytes] = []

    def append(self, payload: bytes) -> None:
        self.seen += 1
        if (self.seen - 1) % self.stride:
            return
        self._kept.append(payload)
        if len(self._kept) >= self.limit:
            del self._kept[1::2]
            self.stride *= 2

    def decoded(self) -> tuple[list[TrackList], int]:
        """The kept lists and how many did not decode."""
        lists, bad = [], 0
        for payload in self._kept:
            try:
                lists.append(decode(payload, TrackList))
            except ProtocolError:
                bad += 1
        return lists, bad

    def newest(self) -> bytes | None:
        return self._kept[-1] if self._kept else None
