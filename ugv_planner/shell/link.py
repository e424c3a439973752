"""The planner's side of the wire: own telemetry and tracks in, setpoints and commands out.

Samples arrive through an :class:`~protocol.session.Inbox` (callbacks only enqueue) and
are parsed here, in the process loop. Telemetry and tracks are kept by frame index so
lockstep can pair frame k's tracks with frame k's own state.
"""

from __future__ import annotations

import logging
import threading
import time

import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.mavlink import PLANNER_SYSTEM, MavlinkParser, MavlinkWriter, state_from, tick_of
from protocol.messages import TrackList, VehicleState, VelocityCommand
from protocol.session import Inbox

__all__ = ["UgvLink"]

ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
Frame = tuple[int, VehicleState, float]
"""(tick, own state, monotonic arrival time)."""


class UgvLink:
    """Subscriptions and publishers of the planner process."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, dt: float,
                 log: logging.Logger) -> None:
        self.keys, self.dt, self.log = keys, dt, log
        self.inbox = Inbox()
        self._subs = [session.declare_subscriber(keys.ugv_telemetry, self.inbox.callback),
                      session.declare_subscriber(keys.uav_tracks, self.inbox.callback)]
        self._command = session.declare_publisher(
            keys.ugv_command, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        self._tx = MavlinkWriter(PLANNER_SYSTEM, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER)
        self._parser = MavlinkParser()
        self.telemetry: dict[int, Frame] = {}
        self.tracks: dict[int, TrackList] = {}
        self._newest_tracks: tuple[TrackList, float] | None = None
        self._acks: list[tuple[int, int]] = []
        self.counts = {"telemetry": 0, "tracks": 0, "setpoints": 0, "dropped": 0}

    def pump(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for samples, then parse everything waiting."""
        first = self.inbox.get(timeout)
        for item in ([first] if first else []) + self.inbox.drain():
            try:
                if item.key == self.keys.uav_tracks:
                    self._on_tracks(decode(item.payload, TrackList))
                else:
                    self._on_telemetry(self._parser.parse(item.payload))
            except ProtocolError as exc:
                self.counts["dropped"] += 1
                self.log.warning("dropped a sample on %s: %s", item.key, exc)

    def _on_tracks(self, tracks: TrackList) -> None:
        self.counts["tracks"] += 1
        self.tracks[tracks.tick] = tracks
        self._newest_tracks = (tracks, time.monotonic())

    def _on_telemetry(self, messages: list[object]) -> None:
        by_type = {m.get_type(): m for m in messages}  # type: ignore[attr-defined]
        if "COMMAND_ACK" in by_type:
            ack = by_type["COMMAND_ACK"]
            self._acks.append((int(ack.command), int(ack.result)))  # type: ignore[attr-defined]
        if "LOCAL_POSITION_NED" in by_type:
            position = by_type["LOCAL_POSITION_NED"]
            state = state_from(position, by_type.get("ATTITUDE"))
            tick = tick_of(position.time_boot_ms, self.dt)  # type: ignore[attr-defined]
            self.telemetry[tick] = (tick, state, time.monotonic())
            self.counts["telemetry"] += 1

    def oldest_telemetry_after(self, tick: int) -> Frame | None:
        later = [k for k in self.telemetry if k > tick]
        return self.telemetry[min(later)] if later else None

    def newest_telemetry(self) -> Frame | None:
        return self.telemetry[max(self.telemetry)] if self.telemetry else None

    def newest_tracks(self) -> tuple[TrackList, float] | None:
        return self._newest_tracks

    def forget_through(self, tick: int) -> None:
        """Drop frames up to ``tick`` (keep the newest telemetry for realtime)."""
        newest = max(self.telemetry, default=tick)
        for k in [k for k in self.telemetry if k <= tick and k != newest]:
            del self.telemetry[k]
        for k in [k for k in self.tracks if k <= tick]:
            del self.tracks[k]

    def send_setpoint(self, command: VelocityCommand) -> None:
        self._command.put(self._tx.velocity_setpoint(command))
        self.counts["setpoints"] += 1

    def arm(self, stop: threading.Event, timeout: float) -> bool:
        """Send ARM until world_sim (the autopilot) ACKs it; False on stop or timeout."""
        deadline = time.monotonic() + timeout
        while not stop.is_set() and time.monotonic() < deadline:
            self._command.put(self._tx.command_long(ARM_DISARM, (1.0,)))
            retry = time.monotonic() + 0.25
            while time.monotonic() < retry and not stop.is_set():
                self.pump(0.05)
                if (ARM_DISARM, mavlink2.MAV_RESULT_ACCEPTED) in self._acks:
                    return True
        if not stop.is_set():
            self.log.error("no COMMAND_ACK for ARM after %.0f s: is world_sim running?", timeout)
        return False

    def disarm(self) -> None:
        self._command.put(self._tx.command_long(ARM_DISARM, (0.0,)))

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
