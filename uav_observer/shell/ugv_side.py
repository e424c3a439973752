"""``uav-observer --platform ugv``: the robot's own perception, a second observer process.

It runs on the UGV's side with the same perception code as the in-process runner
(:class:`uav_observer.onboard.UgvPerception`): the onboard sensor model on world_sim's
truth, placed with the UGV's own pose (its autopilot's telemetry on
``ugv/mavlink/telemetry``, LOCAL_POSITION_NED + ATTITUDE, as a real robot knows its own
state), fused (``onboard.platforms = "fused"``) with the drone's list from ``uav/tracks``,
and published on ``ugv/tracks``, the list the planner then reads.

In lockstep frame k waits for its truth, its telemetry and (fused) the drone's list of
frame k, and the drone's list crosses ``links.tracks`` here, where the robot receives it
(the seeded model the in-process runner applies in the same place; the planner's own
``links.tracks`` is then perfect: protocol.links.planner_side), so the run equals its
in-process twin bit for bit. A frame world_sim publishes again (its setpoint was lost)
is not sensed twice: its list goes out again. In realtime the newest frame is sensed with
the newest pose and the newest drone list.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from contextlib import ExitStack

import zenoh

from protocol.codec import decode, encode
from protocol.errors import ExitCode, ProtocolError
from protocol.keys import RunKeys
from protocol.links import link_feed
from protocol.mavlink import PAYLOAD_MAX
from protocol.messages import TrackList, VehicleState, WorldTruth
from protocol.scenario import Scenario
from protocol.shell.process import peak_rss_mib
from protocol.shell.session import Inbox
from protocol.terrain import TerrainMap
from uav_observer.shell.uav_source import PoseBook, ZenohUavSource

__all__ = ["NODE", "UgvObserverShell"]

NODE = "ugv_observer"
"""The process's name: its log, its liveliness token and its identity under --secure."""
INBOX = 256
DRONE_LISTS_KEPT = 64
"""Drone lists held by frame at most (lockstep waits for a frame's own)."""


class UgvObserverShell:
    """Wires :class:`~uav_observer.onboard.UgvPerception` to Zenoh on the robot's side."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger,
                 terrain: TerrainMap | None = None) -> None:
        from uav_observer.onboard import UgvPerception  # scipy and shapely load here

        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.fused = scenario.onboard.platforms == "fused"
        self.lockstep = scenario.timing.mode == "lockstep"
        # lockstep: links.tracks where the drone's list is consumed, as in-process;
        # realtime: the drone's observer holds its lists on the sending side
        self.drone_link = (link_feed(scenario, "tracks") if self.lockstep and self.fused
                           else None)
        self.perception = UgvPerception(scenario, terrain, self.drone_link)
        self.truths = Inbox(INBOX)
        self.poses = Inbox(INBOX, PAYLOAD_MAX)
        self.drone_inbox = Inbox(INBOX)
        self.poses.on_put = self.drone_inbox.on_put = self.truths.nudge
        self.source = ZenohUavSource(self.poses, scenario.map.dt)
        self.book = PoseBook()
        self.drone: dict[int, TrackList] = {}
        self.newest_drone: TrackList | None = None
        self.pending: list[WorldTruth] = []
        self.answered: tuple[int, bytes] | None = None
        """Lockstep: the newest frame answered and its list, to send again."""
        self.resend = False
        self.counts = {"truths": 0, "poses": 0, "drone_lists": 0, "track_lists": 0,
                       "dropped": 0, "repeated_truths": 0}

    def run(self) -> int:
        k = self.keys
        with ExitStack() as stack:
            stack.enter_context(self.session.declare_subscriber(k.world_truth,
                                                                self.truths.callback))
            stack.enter_context(self.session.declare_subscriber(k.ugv_telemetry,
                                                                self.poses.callback))
            if self.fused:
                stack.enter_context(self.session.declare_subscriber(
                    k.uav_tracks, self.drone_inbox.callback))
            pub = stack.enter_context(self.session.declare_publisher(
                k.ugv_tracks, congestion_control=zenoh.CongestionControl.BLOCK, express=True))
            source = zenoh.SourceInfo(pub.id, 0)
            stack.enter_context(self.session.liveliness().declare_token(k.alive(NODE)))
            stack.callback(self._log_counts)
            self.log.info("observing on the robot (%s, %s perception, %s)",
                          self.scenario.onboard.platforms, self.scenario.onboard.perception,
                          self.scenario.timing.mode)
            while not self.stop.is_set():
                self.truths.wait(0.05)
                for payload in self.step():
                    pub.put(payload, source_info=source)
        return ExitCode.SUCCESS

    def step(self) -> list[bytes]:
        """Take what arrived; the payloads of every frame that can be answered now."""
        self._take()
        out: list[bytes] = []
        if not self.lockstep:
            del self.pending[:-1]
        while self.pending:
            truth = self.pending[0]
            inputs = self._inputs(truth)
            if inputs is None:
                break
            self.pending.pop(0)
            tracks = self._perceive(truth, *inputs)
            payload = encode(dataclasses.replace(tracks, stamp_ns=time.time_ns(),
                                                 source_stamp_ns=truth.stamp_ns))
            self.answered = (truth.tick, payload)
            self.counts["track_lists"] += 1
            out.append(payload)
        if self.resend and self.answered is not None:
            out.append(self.answered[1])
        self.resend = False
        return out

    def _inputs(self, truth: WorldTruth) -> tuple[VehicleState, TrackList | None] | None:
        """The robot's pose and the drone's list for ``truth``'s frame; None: not yet."""
        pose = self.book.at(truth.tick) if self.lockstep else self.book.newest
        if pose is None:
            return None
        if not self.fused:
            return pose, None
        if not self.lockstep:  # a list older than tracks_stale is left out, as over the link
            drone = self.newest_drone
            if drone is not None and truth.t - drone.t > self.scenario.timing.tracks_stale:
                drone = None
            return pose, drone
        drone = self.drone.get(truth.tick)
        return None if drone is None else (pose, drone)

    def _perceive(self, truth: WorldTruth, pose: VehicleState,
                  drone: TrackList | None) -> TrackList:
        return self.perception.update(drone, truth.obstacles, pose, truth.tick, truth.t)

    def _take(self) -> None:
        samples = self.source.poll(0.0)
        self.counts["poses"] += len(samples)
        self.book.add(samples)
        for item in self.drone_inbox.drain():
            try:
                tracks = decode(item.payload, TrackList)
            except ProtocolError as exc:
                self._dropped(item.key, exc)
                continue
            self.counts["drone_lists"] += 1
            self.newest_drone = tracks
            self.drone[tracks.tick] = tracks
        for tick in sorted(self.drone)[:-DRONE_LISTS_KEPT]:
            del self.drone[tick]
        for item in self.truths.drain():
            try:
                truth = decode(item.payload, WorldTruth)
            except ProtocolError as exc:
                self._dropped(item.key, exc)
                continue
            if self._seen(truth.tick):
                continue
            self.counts["truths"] += 1
            self.pending.append(truth)

    def _seen(self, tick: int) -> bool:
        """Lockstep: a frame answered or waiting already (world_sim sent it again)."""
        if not self.lockstep:
            return False
        answered = -1 if self.answered is None else self.answered[0]
        if tick > answered and all(t.tick != tick for t in self.pending):
            return False
        self.counts["repeated_truths"] += 1
        self.resend = self.resend or tick == answered
        return True

    def _dropped(self, key: str, exc: ProtocolError) -> None:
        self.counts["dropped"] += 1
        self.log.warning("dropped a sample on %s: %s", key, exc)

    def _log_counts(self) -> None:
        link = self.drone_link
        links = ({} if link is None or link.channel.perfect else
                 {f"links_tracks_{k}": v for k, v in link.summary().items()})
        self.log.info("counts %s", {**self.counts, **links, "pose_dropped": self.source.dropped,
                                    **self.truths.dropped, "peak_rss_mib": peak_rss_mib()})
