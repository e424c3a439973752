"""Where the observer gets the drone's pose: the simulated UAV, a live MAVLink link or a .tlog.

The shell reads poses through one seam, :class:`UavPoseSource` (docs/style.md, "Swappable
I/O"): ``poll(t)`` returns the new ``(tick, pose)`` samples since the last call.

- :class:`ZenohUavSource`: world_sim's UAV on ``uav/mavlink`` (LOCAL_POSITION_NED + ATTITUDE
  every frame); ``tick`` comes from ``time_boot_ms``, so lockstep pairs each truth frame
  with the pose of the same frame.
- :class:`MavlinkLinkSource`: a real drone on a live link (``udpin:0.0.0.0:14550``,
  ``tcp:host:5760``, a serial device, ...), read without blocking.
- :class:`TlogUavSource`: a recorded ``.tlog`` replayed in simulation time: the pose at
  simulation time ``t`` is the log's newest pose at ``log_start + start_offset + speed * t``
  (held between samples; ``log_start`` is the log's first LOCAL_POSITION_NED).
- :class:`FakeUavSource`: prepared batches, for tests.

A real drone's samples carry ``tick = None`` (its clock is not the simulation's): the
observer then uses the newest pose, also in lockstep, and never waits for "the pose of
this frame". Real poses are in the drone's own local NED frame (origin: its EKF origin,
usually home). :class:`OriginShift` moves them onto the map: ``--uav-origin X,Y`` says
which map point the drone's local origin is (default 0,0: the map *is* the drone's local
frame, as docs/design.md defines it), ``--uav-origin auto`` instead puts the first pose
received on the scenario's ``uav.hover_point``.

pymavlink's ``mavutil`` is imported only here, lazily, and only for a real source, because
it changes process-wide state (docs/stack-notes.md M1-M3): importing it sets
``os.environ['MAVLINK_DIALECT']`` (to ``all`` when unset), ``dialect=`` swaps its
module-global dialect, and the first MAVLink 2 packet sets ``os.environ['MAVLINK20']``.
All harmless in the observer process, which spawns nothing and builds its own frames with
:mod:`protocol.mavlink`.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Protocol

import zenoh

from protocol.errors import CosimError, ProtocolError
from protocol.keys import RunKeys
from protocol.mavlink import PAYLOAD_MAX, MavlinkParser, state_from, tick_of
from protocol.messages import VehicleState
from protocol.scenario import Scenario
from protocol.shell.session import Inbox
from uav_observer.shell.mavlink_sources import MavlinkLinkSource, TlogUavSource

__all__ = [
    "FakeUavSource",
    "MavlinkLinkSource",
    "OriginShift",
    "PoseBook",
    "PoseSample",
    "TlogUavSource",
    "UavPoseSource",
    "ZenohUavSource",
    "add_uav_source_arguments",
    "open_uav_source",
]

log = logging.getLogger(__name__)

PoseSample = tuple[int | None, VehicleState]
"""(frame tick the pose belongs to, or None for a real drone; the pose in map NED)."""
POSE_TYPES = ["LOCAL_POSITION_NED", "ATTITUDE"]
POSE_INBOX = 256
"""Pose payloads waiting at most: a flood drops the oldest (counted in ``dropped``)."""


class UavPoseSource(Protocol):
    """The drone's pose, one seam for the simulated UAV, a live link and a log."""

    @property
    def dropped(self) -> int:
        """Samples that could not be read (counted and logged, never raised)."""
        ...

    def poll(self, t: float) -> list[PoseSample]:
        """New samples since the last call; ``t`` (s) is the newest truth frame's time."""
        ...


class PoseBook:
    """The poses a source delivered: by tick when the source is timed, else the newest."""

    def __init__(self, keep: int = 50) -> None:
        self._by_tick: dict[int, VehicleState] = {}
        self._keep = keep
        self.newest: VehicleState | None = None
        self.timed = False
        """Whether the newest sample carried a tick (the simulated UAV)."""

    def add(self, samples: Iterable[PoseSample]) -> None:
        for tick, pose in samples:
            self.timed = tick is not None
            if tick is None or not self._by_tick or tick >= max(self._by_tick):
                self.newest = pose
            if tick is not None:
                self._by_tick[tick] = pose
        if self._by_tick:
            newest = max(self._by_tick)
            self._by_tick = {k: v for k, v in self._by_tick.items() if k >= newest - self._keep}

    def at(self, tick: int) -> VehicleState | None:
        """The pose of frame ``tick`` (timed sources only)."""
        return self._by_tick.get(tick) if self.timed else None


class ZenohUavSource:
    """The simulated UAV: MAVLink payloads from ``uav/mavlink``, delivered into an Inbox."""

    def __init__(self, inbox: Inbox, dt: float) -> None:
        self.inbox, self._dt = inbox, dt
        self._parser = MavlinkParser()
        self._bad = 0

    @property
    def dropped(self) -> int:
        """Unreadable payloads plus what the inbox's bounds dropped."""
        return self._bad + self.inbox.overflows + self.inbox.oversized

    def __str__(self) -> str:
        return "zenoh uav/mavlink (simulated UAV)"

    def poll(self, t: float) -> list[PoseSample]:
        samples: list[PoseSample] = []
        for item in self.inbox.drain():
            try:
                by_type = {m.get_type(): m for m in self._parser.parse(item.payload)}
                position = by_type.get("LOCAL_POSITION_NED")
                if position is not None:
                    samples.append((tick_of(position.time_boot_ms, self._dt),
                                    state_from(position, by_type.get("ATTITUDE"))))
            except ProtocolError as exc:
                self._bad += 1
                log.warning("dropped a sample on %s: %s", item.key, exc)
        return samples


class OriginShift:
    """A real source's poses moved from the drone's local NED onto the map.

    ``origin`` is the map point of the drone's local origin; None centres the first pose
    on ``hover_point`` instead.
    """

    def __init__(self, inner: UavPoseSource, origin: tuple[float, float] | None,
                 hover_point: tuple[float, float]) -> None:
        self.inner, self.origin, self.hover_point = inner, origin, hover_point
        self.shift: tuple[float, float] | None = origin

    def __str__(self) -> str:
        where = "auto (first pose on the hover point)" if self.origin is None else self.origin
        return f"{self.inner}, origin {where}"

    @property
    def dropped(self) -> int:
        return self.inner.dropped

    def poll(self, t: float) -> list[PoseSample]:
        samples = self.inner.poll(t)
        if self.shift is None and samples:
            first = samples[0][1]
            self.shift = (self.hover_point[0] - first.x, self.hover_point[1] - first.y)
            log.info("uav origin auto: shifting poses by (%.2f, %.2f) m", *self.shift)
        if self.shift is None:
            return samples
        dx, dy = self.shift
        return [(tick, dataclasses.replace(pose, x=pose.x + dx, y=pose.y + dy))
                for tick, pose in samples]


class FakeUavSource:
    """Prepared batches, one per ``poll`` (then none); records the times it was polled at."""

    def __init__(self, batches: Iterable[Sequence[PoseSample]]) -> None:
        self._batches = deque(list(b) for b in batches)
        self.polled_at: list[float] = []
        self.dropped = 0

    def __str__(self) -> str:
        return "fake"

    def poll(self, t: float) -> list[PoseSample]:
        self.polled_at.append(t)
        return self._batches.popleft() if self._batches else []


def _origin(text: str) -> tuple[float, float] | str:
    if text == "auto":
        return text
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Y (m) or auto") from None
    return x, y


def add_uav_source_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags choosing the pose source: the Zenoh key (default), a live link or a .tlog."""
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--uav-link", metavar="URL",
                       help="real drone on a live MAVLink link (mavutil URL, e.g. "
                            "udpin:0.0.0.0:14550) instead of uav/mavlink")
    which.add_argument("--uav-tlog", metavar="FILE",
                       help="replay a recorded .tlog in simulation time instead of uav/mavlink")
    parser.add_argument("--uav-tlog-start", type=float, metavar="S",
                        help="log time (s after its first pose) at simulation time 0 "
                             "(default: 0)")
    parser.add_argument("--uav-tlog-speed", type=float, metavar="F",
                        help="log seconds per simulated second (default: 1)")
    parser.add_argument("--source-system", type=int, metavar="N",
                        help="MAVLink system id of the drone on --uav-link / in --uav-tlog "
                             "(default: the first seen, logged; world_sim's UAV "
                             "is 2)")
    parser.add_argument("--uav-origin", type=_origin, metavar="X,Y|auto",
                        help="map point (m) of a real drone's local NED origin (default: "
                             "0,0); auto puts its first pose on the scenario's hover point")


@contextmanager
def open_uav_source(args: argparse.Namespace, session: zenoh.Session, keys: RunKeys,
                    scenario: Scenario) -> Iterator[UavPoseSource]:
    """The source the flags ask for, open for the ``with`` block."""
    if args.uav_tlog is None and (args.uav_tlog_start, args.uav_tlog_speed) != (None, None):
        raise CosimError("--uav-tlog-start and --uav-tlog-speed apply only to --uav-tlog")
    if args.uav_link is None and args.uav_tlog is None:
        if args.uav_origin is not None or args.source_system is not None:
            raise CosimError("--uav-origin and --source-system apply only to --uav-link or "
                             "--uav-tlog")
        inbox = Inbox(POSE_INBOX, PAYLOAD_MAX)
        with session.declare_subscriber(keys.uav_mavlink, inbox.callback):
            yield ZenohUavSource(inbox, scenario.map.dt)
        return
    origin = None if args.uav_origin == "auto" else args.uav_origin or (0.0, 0.0)
    if args.uav_tlog is not None:
        replay = TlogUavSource(args.uav_tlog, 1.0 if args.uav_tlog_speed is None
                               else args.uav_tlog_speed, args.uav_tlog_start or 0.0,
                               args.source_system)
        yield OriginShift(replay, origin, scenario.uav.hover_point)
        return
    link = MavlinkLinkSource(args.uav_link, args.source_system)
    try:
        yield OriginShift(link, origin, scenario.uav.hover_point)
    finally:
        link.close()
