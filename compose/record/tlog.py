"""The recorder's ``.tlog`` files: all MAVLink of a run, and one file per vehicle.

``run.tlog`` holds every frame (both vehicles and the planner's commands), as before;
``run-ugv.tlog`` (``ugv/mavlink/*``: the UGV, system 1, and its commander's frames) and
``run-uav.tlog`` (``uav/mavlink``: the UAV, system 2) hold one vehicle each, so
``uav-observer --uav-tlog run-uav.tlog`` replays the drone without a filter. Every stamp
is simulation time: the first frame's receive time plus the frame's ``time_boot_ms``
(frames without one, such as HEARTBEAT, take the newest of their key), so a lockstep run
recorded at 50x real time replays at its own pace. Format: 8-byte big-endian
microseconds (low 2 bits 0, as mavutil writes) then the raw frame.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any, BinaryIO

__all__ = ["TlogFiles", "vehicle_paths"]


def vehicle_paths(path: Path) -> dict[str, Path]:
    """``run.tlog`` -> {"ugv": run-ugv.tlog, "uav": run-uav.tlog}."""
    return {v: path.with_name(f"{path.stem}-{v}{path.suffix}") for v in ("ugv", "uav")}


class TlogFiles:
    """The combined tlog and one per vehicle, stamped with simulation time."""

    def __init__(self, path: Path | str, uav_key: str) -> None:
        self.path = Path(path)
        self.uav_key = uav_key
        self._files: dict[str, BinaryIO] = {}
        try:
            for name, each in {"all": self.path, **vehicle_paths(self.path)}.items():
                self._files[name] = each.open("wb")
        except OSError:
            self.close()
            raise
        self._epoch_us: int | None = None
        self._t_ms: dict[str, int] = {}
        self.frames = 0

    def write(self, key: str, frames: list[Any], receive_ns: int) -> None:
        """Append ``frames`` (parsed pymavlink messages) received on ``key``."""
        if self._epoch_us is None:
            self._epoch_us = receive_ns // 1000
        chunks = []
        for frame in frames:
            t_ms = getattr(frame, "time_boot_ms", None)
            if t_ms is not None:
                self._t_ms[key] = int(t_ms)
            stamp = (self._epoch_us + self._t_ms.get(key, 0) * 1000) & ~3
            chunks.append(struct.pack(">Q", stamp) + bytes(frame.get_msgbuf()))
        data = b"".join(chunks)
        for name in ("all", "uav" if key == self.uav_key else "ugv"):
            self._files[name].write(data)
            self._files[name].flush()
        self.frames += len(frames)

    def close(self) -> None:
        for f in self._files.values():
            f.close()
