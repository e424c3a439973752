"""The drone's pose from real MAVLink: a live link (``--uav-link``) or a ``.tlog`` (``--uav-tlog``).

Both take one vehicle's poses: ``--source-system N``, or by default the first system
whose LOCAL_POSITION_NED or ATTITUDE arrives (logged, with the others seen), since a link or a log
may carry several vehicles (world_sim's ``--mavlink-out`` carries the UGV, system 1, and
the UAV, system 2). A live link that delivers nothing is warned about after 2 s, then
every 5 s. pymavlink's ``mavutil`` is imported lazily, see :mod:`.uav_source`.
"""

from __future__ import annotations

import bisect
import logging
import math
from pathlib import Path
from typing import Any

from protocol.errors import CosimError, ProtocolError
from protocol.mavlink import check_link_url, state_from
from protocol.messages import VehicleState
from protocol.shell.silence import LinkSilence

__all__ = ["MavlinkLinkSource", "SystemFilter", "TlogUavSource", "read_tlog_poses"]

log = logging.getLogger(__name__)

PoseSample = tuple[int | None, VehicleState]
POSE_TYPES = ["LOCAL_POSITION_NED", "ATTITUDE"]
STAMP_SLACK = 1e-6
"""Seconds a log stamp may read late: epoch seconds as floats carry ~0.2 us of rounding."""


class SystemFilter:
    """Keeps one MAVLink system's messages: ``system``, or the first one seen."""

    def __init__(self, system: int | None, where: str) -> None:
        self.system, self.where = system, where
        self.others: set[int] = set()

    def keep(self, msg: Any) -> bool:
        source = msg.get_srcSystem()
        if self.system is None:
            self.system = source
            log.info("%s: taking the poses of system %d (the first seen; --source-system "
                     "chooses)", self.where, source)
        if source == self.system:
            return True
        if source not in self.others:
            self.others.add(source)
            log.info("%s: skipping system %d (poses from system %s)", self.where, source,
                     self.system)
        return False


class _PoseFold:
    """Folds LOCAL_POSITION_NED and ATTITUDE messages into poses (newest of each)."""

    def __init__(self) -> None:
        self.position: Any = None
        self.attitude: Any = None
        self.dropped = 0

    def add(self, msg: Any) -> VehicleState | None:
        """The pose after ``msg``, or None (no position yet, or an unreadable value)."""
        if msg.get_type() == "ATTITUDE":
            if not math.isfinite(msg.yaw):
                self._drop("ATTITUDE holds a non-finite yaw")
                return None
            self.attitude = msg
        else:
            self.position = msg
        if self.position is None:
            return None
        try:
            return state_from(self.position, self.attitude)
        except ProtocolError as exc:
            self.position = None
            self._drop(str(exc))
            return None

    def _drop(self, reason: str) -> None:
        self.dropped += 1
        log.warning("dropped a UAV pose message: %s", reason)


def _mavutil() -> Any:
    from pymavlink import mavutil  # lazy: see the module docstring for its side effects

    return mavutil


class MavlinkLinkSource:
    """A real drone on a live MAVLink link, e.g. ``udpin:0.0.0.0:14550``.

    A ``udpin:`` endpoint hears nothing until the drone (or a GCS forwarding it) sends to
    it, and cannot send before that (stack-notes M7); the source only listens.
    """

    def __init__(self, url: str, source_system: int | None = None) -> None:
        self.url = url
        try:
            check_link_url(url)
            self._conn = _mavutil().mavlink_connection(url, dialect="common")
        except ProtocolError as exc:
            raise CosimError(f"--uav-link {exc}") from None
        except (OSError, ValueError) as exc:
            raise CosimError(f"--uav-link {url}: {exc}") from None
        self._fold = _PoseFold()
        self._filter = SystemFilter(source_system, f"--uav-link {url}")
        self.silence = LinkSilence(f"--uav-link {url}", log)

    def __str__(self) -> str:
        return f"MAVLink link {self.url}"

    @property
    def dropped(self) -> int:
        return self._fold.dropped

    def poll(self, t: float) -> list[PoseSample]:
        samples: list[PoseSample] = []
        while (msg := self._conn.recv_match(type=POSE_TYPES, blocking=False)) is not None:
            if not self._filter.keep(msg):
                continue
            self.silence.heard()
            pose = self._fold.add(msg)
            if pose is not None:
                samples.append((None, pose))
        self.silence.check()
        return samples

    def close(self) -> None:
        self._conn.close()


def read_tlog_poses(path: Path, source_system: int | None = None
                    ) -> tuple[list[float], list[VehicleState], int]:
    """(times (s) since the first LOCAL_POSITION_NED, poses, dropped) of a ``.tlog``.

    Every LOCAL_POSITION_NED or ATTITUDE from the first position on gives a pose (newest
    position, newest yaw), timed by the log's own receive stamps.
    """
    mavutil = _mavutil()
    mavutil.set_dialect("common")
    # mavlogfile, not mavlink_connection(path): the latter *executes* a path that contains
    # "/bin/" or ends in ".elf", and treats a missing file as a serial port.
    conn = mavutil.mavlogfile(str(path))
    fold, stamps, poses = _PoseFold(), [], []
    which = SystemFilter(source_system, f"--uav-tlog {path}")
    try:
        while (msg := conn.recv_match(type=POSE_TYPES)) is not None:
            if not which.keep(msg):
                continue
            pose = fold.add(msg)
            if pose is not None:
                stamps.append(float(msg._timestamp))
                poses.append(pose)
    finally:
        conn.close()
    if not poses:
        raise CosimError(f"--uav-tlog {path}: no LOCAL_POSITION_NED in the log")
    return [s - stamps[0] for s in stamps], poses, fold.dropped


class TlogUavSource:
    """A recorded flight replayed in simulation time (see the module docstring)."""

    def __init__(self, path: Path | str, speed: float = 1.0, start_offset: float = 0.0,
                 source_system: int | None = None) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise CosimError(f"--uav-tlog: {self.path} is not a file")
        if not (speed > 0.0 and math.isfinite(speed)):
            raise CosimError(f"--uav-tlog-speed: {speed} is not a positive number")
        self.speed, self.start_offset = speed, start_offset
        self.times, self.poses, self.dropped = read_tlog_poses(self.path, source_system)
        if not 0.0 <= start_offset <= self.duration:
            raise CosimError(f"--uav-tlog-start: {start_offset} s is outside the log's "
                             f"poses (0 to {self.duration:.1f} s)")
        self._index = -1

    def __str__(self) -> str:
        return (f"tlog {self.path} ({len(self.poses)} poses over {self.duration:.1f} s, "
                f"start {self.start_offset:g} s, speed {self.speed:g})")

    @property
    def duration(self) -> float:
        """Time (s) from the log's first pose to its last."""
        return self.times[-1]

    def index_at(self, t: float) -> int:
        """Index of the log sample in force at simulation time ``t`` (s)."""
        log_time = self.start_offset + self.speed * max(t, 0.0)
        # + STAMP_SLACK: tlog stamps are whole microseconds read back as float epoch seconds
        return max(bisect.bisect_right(self.times, log_time + STAMP_SLACK) - 1, 0)

    def pose_at(self, t: float) -> VehicleState:
        """The log's pose at simulation time ``t`` (s); the last one after the log ends."""
        return self.poses[self.index_at(t)]

    def poll(self, t: float) -> list[PoseSample]:
        index = self.index_at(t)
        if index == self._index:
            return []
        if index == len(self.poses) - 1:
            log.info("tlog replay reached its last pose at t=%.1f s: holding it", t)
        self._index = index
        return [(None, self.poses[index])]


