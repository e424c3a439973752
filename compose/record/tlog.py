"""The recorder's ``.tlog`` files: all MAVLink of a run, and one file per vehicle.

``run.tlog`` holds every frame (every vehicle and the planners' commands), as before.
A one-vehicle run also writes ``run-ugv.tlog`` (``ugv/mavlink/*``: the UGV, system 1,
and its commander's frames) and ``run-uav.tlog`` (``uav/mavlink``: the UAV, system 2); a
fleet (protocol.fleet) writes one file per vehicle named by its id instead,
``run-ugv-<id>.tlog`` (``ugv/<id>/mavlink/*``) and ``run-uav-<id>.tlog``
(``uav/<id>/mavlink``), each holding that vehicle's system id alone
(protocol.fleet_processes), so ``uav-observer --uav-tlog run-uav-west.tlog`` replays one
drone without a filter. Every stamp is simulation time: the first frame's receive time
plus the frame's ``time_boot_ms`` (frames without one, such as HEARTBEAT, take the newest
of their key), so a lockstep run recorded at 50x real time replays at its own pace.
Format: 8-byte big-endian microseconds (low 2 bits 0, as mavutil writes) then the raw frame.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, BinaryIO

from protocol.fleet import is_fleet, uav_ids, ugv_ids
from protocol.keys import RunKeys
from protocol.scenario import Scenario

__all__ = ["ONE_VEHICLE", "TlogFiles", "tlog_routes", "vehicle_paths"]

ONE_VEHICLE = ("ugv", "uav")
"""The per-vehicle file suffixes of a one-vehicle run."""


def vehicle_paths(path: Path, names: Iterable[str] = ONE_VEHICLE) -> dict[str, Path]:
    """``run.tlog`` -> {"ugv": run-ugv.tlog, "uav": run-uav.tlog} (or ``names``')."""
    return {v: path.with_name(f"{path.stem}-{v}{path.suffix}") for v in names}


def tlog_routes(keys: RunKeys, scenario: Scenario | None = None) -> dict[str, str]:
    """MAVLink key -> the suffix of the vehicle file its frames go to: ``ugv``/``uav``
    for a one-vehicle run, ``ugv-<id>``/``uav-<id>`` per vehicle of a fleet."""
    if scenario is None or not is_fleet(scenario):
        return {keys.ugv_telemetry: "ugv", keys.ugv_command: "ugv", keys.uav_mavlink: "uav"}
    out: dict[str, str] = {}
    for u in ugv_ids(scenario):
        own = keys.of_vehicles(u)
        out[own.ugv_telemetry] = out[own.ugv_command] = f"ugv-{u}"
    for d in uav_ids(scenario):
        out[keys.of_vehicles("", d).uav_mavlink] = f"uav-{d}"
    return out


class TlogFiles:
    """The combined tlog and one per vehicle, stamped with simulation time."""

    def __init__(self, path: Path | str, routes: Mapping[str, str]) -> None:
        self.path = Path(path)
        self._files: dict[str, BinaryIO] = {}
        self._written: set[str] = set()
        self._routes: dict[str, str] = {}
        try:
            self._files["all"] = self.path.open("wb")
            self.route(routes)
        except OSError:
            self.close()
            raise
        self._epoch_us: int | None = None
        self._t_ms: dict[str, int] = {}
        self.frames = 0

    @property
    def vehicle_files(self) -> list[Path]:
        """The per-vehicle files open now."""
        return list(vehicle_paths(self.path, [n for n in self._files if n != "all"]).values())

    def route(self, routes: Mapping[str, str]) -> None:
        """Send each key's frames to its vehicle's file from now on: a scenario learnt
        after the start (a fleet) replaces the one-vehicle files, removed while empty."""
        names = set(routes.values())
        for name in [n for n in self._files if n != "all" and n not in names]:
            if name not in self._written:
                self._files.pop(name).close()
                vehicle_paths(self.path, [name])[name].unlink(missing_ok=True)
        for name, each in vehicle_paths(self.path, sorted(names - set(self._files))).items():
            self._files[name] = each.open("wb")
        self._routes = dict(routes)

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
        vehicle = self._routes.get(key)
        names = ["all", *([vehicle] if vehicle is not None and vehicle in self._files else [])]
        for name in names:
            self._files[name].write(data)
            self._files[name].flush()
            self._written.add(name)
        self.frames += len(frames)

    def close(self) -> None:
        for f in self._files.values():
            f.close()
