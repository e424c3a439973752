"""The bridge's loop: Zenoh samples in, DDS samples out, /cmd_vel to setpoints.

Callbacks only enqueue (an :class:`~protocol.shell.session.Inbox`); the loop decodes each
sample, converts it with the pure core and writes it. As a listener the bridge sends
nothing into the run, so a lockstep run with it gives the same frames as without it. As
the commander (``--command``, world_sim's ``--commander ros2_bridge``) it answers each
frame with one setpoint before anything else, and a lockstep world_sim waits for it.
Bad input is counted and logged (the first, then every ``LOG_EVERY``-th of a kind), never
obeyed: an undecodable Zenoh payload, a /cmd_vel with a non-finite value.
"""

from __future__ import annotations

import logging
import threading
from contextlib import ExitStack

import zenoh

from protocol.codec import decode
from protocol.errors import ExitCode, ProtocolError
from protocol.keys import RunKeys
from protocol.maps import OccupancyMap
from protocol.mavlink import PAYLOAD_MAX
from protocol.messages import PlanState, TrackList, WorldTruth
from protocol.scenario import Scenario
from protocol.shell.process import peak_rss_mib
from protocol.shell.session import Inbox, Received, take
from protocol.signing import Signing
from ros2_bridge.commander import CmdVel, CmdVelGate
from ros2_bridge.convert import (
    clock_of,
    detections_of,
    odometry_of,
    path_of,
    static_transforms,
    transforms_of,
    uav_pose_of,
)
from ros2_bridge.grid import grid_of
from ros2_bridge.shell.dds import DdsSide
from ros2_bridge.shell.mavlink_command import MavlinkCommander

__all__ = ["INBOX", "LOG_EVERY", "BridgeShell"]

INBOX = 8192
"""Zenoh samples waiting at most: a lockstep run faster than DDS writes queues here."""
LOG_EVERY = 100
FLUSH = 2.0
"""Seconds the bridge waits at the end for its readers to acknowledge the last samples."""
MATCHED_TOPICS = ["/clock", "/tf", "/ugv/odom", "/uav/pose", "/uav/tracks"]


class BridgeShell:
    """One run bridged to one DDS domain; commands the UGV when ``commander`` is given."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger, dds: DdsSide,
                 command: bool, signing: Signing | None = None) -> None:
        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.dds = dds
        self.inbox = Inbox(INBOX, max_payloads={keys.ugv_telemetry: PAYLOAD_MAX})
        self.commander = MavlinkCommander(session, keys, log, signing) if command else None
        self.gate = CmdVelGate()
        self.now = 0.0
        """Simulation time of the newest frame (s)."""
        self.map_version = 0
        """Version of the drone's map last written on /map (0: none yet)."""
        self.counts = {"frames": 0, "tracks": 0, "plans": 0, "maps": 0, "dropped": 0,
                       "cmd_vel": 0,
                       "cmd_vel_rejected": 0, "cmd_vel_superseded": 0, "setpoints": 0}

    def run(self, wait_readers: int, start_timeout: float) -> int:
        keys = [self.keys.world_truth, self.keys.uav_tracks, self.keys.ugv_plan]
        if not self.scenario.terrain.empty:  # the drone maps terrain only where there is some
            keys.append(self.keys.uav_map)
        if self.commander is not None:
            keys.append(self.keys.ugv_telemetry)
        with ExitStack() as stack:
            for key in keys:
                stack.enter_context(self.session.declare_subscriber(key, self.inbox.callback))
            stack.callback(self._log_counts)
            self.dds.write("/tf_static", static_transforms())
            if wait_readers and not self.dds.wait_matched(MATCHED_TOPICS, wait_readers,
                                                          start_timeout, self.stop.is_set):
                if self.stop.is_set():
                    return ExitCode.STOPPED
                self.log.error("--wait-readers %d: not matched on %s after %.0f s",
                               wait_readers, MATCHED_TOPICS, start_timeout)
                return ExitCode.PEER_UNAVAILABLE
            if self.commander is not None and not self.commander.arm(
                    lambda timeout: self._step(take(self.inbox, timeout)), self.stop,
                    start_timeout):
                return ExitCode.STOPPED if self.stop.is_set() else ExitCode.BAD_INPUT
            with self.session.liveliness().declare_token(self.keys.alive("ros2_bridge")):
                self.log.info("run %s on DDS domain %d%s", self.keys.run,
                              self.dds.participant.domain_id,
                              ", commanding the UGV from /cmd_vel" if self.commander else "")
                while not self.stop.is_set():
                    self._step(take(self.inbox, 0.05))
                self._step(self.inbox.drain())  # what arrived before the stop
            if self.commander is not None:
                self.commander.disarm()
            self.dds.flush(FLUSH)
        return ExitCode.SUCCESS

    def _log_counts(self) -> None:
        self.counts["cmd_vel_superseded"] = self.gate.superseded
        self.log.info("counts %s", {**self.counts, **self.inbox.dropped,
                                    "peak_rss_mib": peak_rss_mib()})

    def _warn(self, kind: str, text: str) -> None:
        """Count one bad input of ``kind``; log the first and every LOG_EVERY-th."""
        self.counts[kind] += 1
        if self.counts[kind] % LOG_EVERY == 1:
            self.log.warning("%s (%d so far)", text, self.counts[kind])

    def _step(self, items: list[Received]) -> None:
        self._absorb(self.dds.take_cmd_vel())
        for item in items:
            try:
                self._on_sample(item)
            except ProtocolError as exc:
                self._warn("dropped", f"dropped a sample on {item.key}: {exc}")

    def _on_sample(self, item: Received) -> None:
        if item.key == self.keys.world_truth:
            self._on_truth(decode(item.payload, WorldTruth))
        elif item.key == self.keys.uav_tracks:
            self.dds.write("/uav/tracks", detections_of(decode(item.payload, TrackList)))
            self.counts["tracks"] += 1
        elif item.key == self.keys.ugv_plan:
            plan = decode(item.payload, PlanState)
            self.dds.write("/ugv/plan", path_of(plan, self.scenario.waypoints))
            self.counts["plans"] += 1
        elif item.key == self.keys.uav_map:
            self._on_map(decode(item.payload, OccupancyMap))
        elif self.commander is not None:
            self.commander.on_telemetry(item.payload)

    def _on_map(self, occupancy: OccupancyMap) -> None:
        """Write a new version of the drone's map; the observer repeats an unchanged one
        on every beat, which /map (transient local) already holds."""
        if occupancy.version <= self.map_version:
            return
        try:
            grid = grid_of(occupancy)
        except ValueError as exc:
            raise ProtocolError(f"uav/map: {exc}") from None
        self.dds.write("/map", grid)
        self.map_version = occupancy.version
        self.counts["maps"] += 1

    def _on_truth(self, truth: WorldTruth) -> None:
        self.now = truth.t
        if self.commander is not None:  # first: a lockstep world_sim waits for it
            self._absorb(self.dds.take_cmd_vel())
            self.commander.send(self.gate.setpoint(truth.tick, truth.t, truth.ugv,
                                                   self.scenario.map.dt))
            self.gate = self.gate.pruned(truth.t)
            self.counts["setpoints"] += 1
        self.dds.write("/clock", clock_of(truth))
        self.dds.write("/tf", transforms_of(truth))
        self.dds.write("/ugv/odom", odometry_of(truth))
        self.dds.write("/uav/pose", uav_pose_of(truth))
        self.counts["frames"] += 1

    def _absorb(self, taken: list[CmdVel]) -> None:
        """Offer each /cmd_vel twist to the gate (ros2_bridge.commander says which is in
        force when); a bad one is counted and logged."""
        for cmd in taken:
            self.counts["cmd_vel"] += 1
            gate, problem = self.gate.offer(cmd, self.now)
            if problem is not None:
                self._warn("cmd_vel_rejected", f"rejected /cmd_vel: {problem}")
                continue
            self.gate = gate
