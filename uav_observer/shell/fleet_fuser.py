"""``uav-observer --platform ugv --vehicle ID``: one fleet UGV's list, fused from its drones'.

A fleet UGV served by several drones plans on one list, as the one-vehicle robot does:
this process, on the robot's side where its own perception runs, reads the lists of the
drones serving it (``uav/<drone>/tracks``, in ``[[uavs]]`` order), fuses them track to
track (uav_observer.fusion.TrackFusion, the first drone's list fused with each next one's,
as compose.run.fleet_inprocess does) and publishes the result on ``ugv/<id>/tracks``, the
key that UGV's planner reads (protocol.fleet_processes.planner_tracks_key). In lockstep frame k
waits for frame k's list of every serving drone; a drone list that comes again (world_sim
published the frame again) sends the fused list of that frame again.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from contextlib import ExitStack

import zenoh

from protocol.codec import decode, encode
from protocol.errors import CosimError, ExitCode, ProtocolError
from protocol.fleet import is_fleet, serving, uav_ids
from protocol.fleet_processes import UgvSeat, node_name, refuse_processes, ugv_seat
from protocol.messages import TrackList
from protocol.scenario import Scenario
from protocol.shell.process import Process, peak_rss_mib
from protocol.shell.session import Inbox, Received, take
from protocol.shell.world_end import WorldEnd

__all__ = ["FleetFuser", "run_fuser"]

INBOX = 256
KEPT = 64
"""Frames of drone lists held at most (lockstep waits for a frame's own)."""


def run_fuser(ctx: Process, vehicle: str) -> int:
    """The process body of one fleet UGV's fuser (uav_observer.process)."""
    scenario = ctx.scenario
    if not is_fleet(scenario) or not vehicle:
        raise CosimError("--vehicle: the fuser of a fleet UGV needs a fleet scenario and "
                         "the UGV's id" if not vehicle else
                         f"--vehicle: {vehicle!r} given, but {scenario.name!r} is not a "
                         "fleet scenario")
    refuse_processes(scenario)
    seat = ugv_seat(scenario, ctx.keys, vehicle)
    drones = [uav_ids(scenario)[j] for j in serving(scenario)[seat.index]]
    if len(drones) < 2:
        raise CosimError(f"--vehicle: {vehicle!r} is served by one drone ({drones[0]}): its "
                         "planner reads that drone's list, there is nothing to fuse")
    with WorldEnd(ctx.session, ctx.keys, ctx.stop) as world:
        code = FleetFuser(ctx.session, scenario, seat, drones, ctx.stop, ctx.log).run()
        return code if world.status is None else world.status


class FleetFuser:
    """Fuses frame k's lists of the drones serving one UGV, in their order."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, seat: UgvSeat,
                 drones: list[str], stop: threading.Event, log: logging.Logger) -> None:
        from uav_observer.fusion import TrackFusion  # scipy loads here
        from uav_observer.kalman import Kinematics

        self.session, self.seat, self.stop, self.log = session, seat, stop, log
        self.keys = [seat.keys.of_vehicles("", d).uav_tracks for d in drones]
        o = scenario.obstacles
        self.fusion = TrackFusion(Kinematics("cv", o.max_acceleration,
                                             scenario.tracker.process_noise),
                                  scenario.tracker.gate_probability)
        self.inbox = Inbox(INBOX)
        self.lists: dict[int, dict[str, TrackList]] = {}
        self.answered: tuple[int, bytes] | None = None
        self.counts = {"drone_lists": 0, "track_lists": 0, "dropped": 0, "repeated": 0}

    def run(self) -> int:
        with ExitStack() as stack:
            for key in self.keys:
                stack.enter_context(self.session.declare_subscriber(key, self.inbox.callback))
            pub = stack.enter_context(self.session.declare_publisher(
                self.seat.keys.ugv_tracks, congestion_control=zenoh.CongestionControl.BLOCK,
                express=True))
            source = zenoh.SourceInfo(pub.id, 0)
            stack.enter_context(self.session.liveliness().declare_token(
                self.seat.keys.alive(node_name("ugv_observer", self.seat.id))))
            stack.callback(lambda: self.log.info("counts %s", {
                **self.counts, **self.inbox.dropped, "peak_rss_mib": peak_rss_mib()}))
            self.log.info("fusing the lists of %d drones for UGV %s", len(self.keys),
                          self.seat.id)
            while not self.stop.is_set():
                for payload in self.step(take(self.inbox, 0.05)):
                    pub.put(payload, source_info=source)
        return ExitCode.SUCCESS

    def step(self, items: list[Received]) -> list[bytes]:
        """Take what arrived; the payloads of every frame that can be fused now."""
        answered = -1 if self.answered is None else self.answered[0]
        out: list[bytes] = []
        for item in items:
            try:
                tracks = decode(item.payload, TrackList)
            except ProtocolError as exc:
                self.counts["dropped"] += 1
                self.log.warning("dropped a sample on %s: %s", item.key, exc)
                continue
            self.counts["drone_lists"] += 1
            if tracks.tick <= answered:
                self.counts["repeated"] += 1
                if self.answered is not None and tracks.tick == answered:
                    out.append(self.answered[1])
                continue
            self.lists.setdefault(tracks.tick, {})[str(item.key)] = tracks
        for tick in sorted(self.lists):
            frame = self.lists[tick]
            if len(frame) < len(self.keys):
                break
            del self.lists[tick]
            out.append(self._fuse(tick, [frame[k] for k in self.keys]))
        for tick in sorted(self.lists)[:-KEPT]:
            del self.lists[tick]
        return list(dict.fromkeys(out))

    def _fuse(self, tick: int, lists: list[TrackList]) -> bytes:
        tracks = lists[0]
        for other in lists[1:]:
            tracks = self.fusion.fuse(other, tracks, tick, lists[0].t)
        payload = encode(dataclasses.replace(tracks, stamp_ns=time.time_ns()))
        self.answered = (tick, payload)
        self.counts["track_lists"] += 1
        return payload
