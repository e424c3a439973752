"""The planner's side of the wire: own telemetry and tracks in, setpoints and commands out.

Samples arrive through an :class:`~protocol.shell.session.Inbox` (callbacks only enqueue) and
are parsed here, in the process loop. Telemetry and tracks are kept by frame index so
lockstep can pair frame k's tracks with frame k's own state. With a signing key
(``ugv-planner --mavlink-key``, :meth:`UgvLink.sign_with`) every setpoint and command is
a signed MAVLink 2 frame, on Zenoh and on a vehicle link alike.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack
from typing import Any

import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.mavlink import (
    ARM_DISARM,
    PAYLOAD_MAX,
    PLANNER_SYSTEM,
    UGV_SYSTEM,
    MavlinkParser,
    MavlinkWriter,
    state_from,
    tick_of,
)
from protocol.messages import TrackList, VehicleState, VelocityCommand
from protocol.plausibility import MotionLimits, implausible_telemetry, implausible_tracks
from protocol.shell.session import Inbox, take
from protocol.signing import Signing, signing_timestamp
from ugv_planner.shell.vehicle_link import VehicleLink

__all__ = ["UgvLink"]

SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
OFFBOARD = 6.0
"""PX4's custom main mode OFFBOARD (world_sim: GUIDED)."""
Frame = tuple[int, VehicleState, float]
"""(tick, own state, monotonic arrival time)."""
TIME_JUMP = 2.0
"""Simulated seconds telemetry may run ahead of the newest frame believed; more is a
forged or broken stamp (world_sim's frames are contiguous, a stall does not skip ticks)."""
REANCHOR = 3
"""Contiguous frames far behind the newest believed that make the planner believe them."""
INBOX = 512
REARM_EVERY = 0.5
"""Seconds between ARM requests while the vehicle reports itself disarmed."""


class UgvLink:
    """Subscriptions and publishers of the planner process."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, dt: float,
                 log: logging.Logger, vehicle: VehicleLink | None = None,
                 limits: tuple[MotionLimits, MotionLimits] | None = None,
                 tracks_key: str | None = None) -> None:
        self.keys, self.dt, self.log, self.vehicle = keys, dt, log, vehicle
        self.tracks_key = keys.uav_tracks if tracks_key is None else tracks_key
        """The track list planned on: the drone's, or the robot's own (ugv/tracks)."""
        self.limits = limits
        """(the UGV's, the obstacles') motion limits: frames that break them are not
        believed (protocol.plausibility); None believes any motion."""
        self.inbox = Inbox(INBOX, max_payloads={keys.ugv_telemetry: PAYLOAD_MAX})
        self._subs = ExitStack()
        self._subs.enter_context(session.declare_subscriber(self.tracks_key,
                                                            self.inbox.callback))
        if vehicle is None:  # else the vehicle's telemetry and commands use its link
            self._subs.enter_context(session.declare_subscriber(keys.ugv_telemetry,
                                                                self.inbox.callback))
            self._command: Any = session.declare_publisher(
                keys.ugv_command, congestion_control=zenoh.CongestionControl.BLOCK,
                express=True)
        else:
            self._command = _LinkPublisher(vehicle)
        self._tx = MavlinkWriter(PLANNER_SYSTEM, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER)
        self.system = UGV_SYSTEM
        """The UGV's MAVLink system id (a fleet's: protocol.fleet_processes.ugv_system)."""
        self.put_setpoint: Callable[[bytes], object] = self._command.put
        """Where setpoints go (in realtime through ``links.command``'s sending side)."""
        self.tracks_aged_by_stamp = False
        """Date a track list from its sender's stamp instead of its arrival (realtime with
        a modelled track link: the link held it; the clocks are the same host's or
        synchronised), at most TIME_JUMP back."""
        self._parser = MavlinkParser()
        self.telemetry: dict[int, Frame] = {}
        self.tracks: dict[int, TrackList] = {}
        self._newest_tracks: tuple[TrackList, float] | None = None
        self._acks: list[tuple[int, int]] = []
        self.counts = {"telemetry": 0, "tracks": 0, "setpoints": 0, "dropped": 0,
                       "time_jumps": 0, "foreign_telemetry": 0, "foreign_tracks": 0,
                       "rearms": 0, "implausible_telemetry": 0, "implausible_tracks": 0,
                       "track_repeats": 0}
        self.track_source: str | None = None
        """Zenoh id of the observer whose tracks are believed (the first one seen)."""
        self._newest_tick: int | None = None
        self._believed: tuple[int, VehicleState] | None = None
        """The newest own frame believed (tick, state)."""
        self._believed_tracks: TrackList | None = None
        self._rewind: list[int] = []
        self._want_armed = False
        self._next_rearm = 0.0

    def pump(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for samples, then parse everything waiting."""
        items = take(self.inbox, timeout if self.vehicle is None else min(timeout, 0.01))
        if self.vehicle is not None:
            self._pump_vehicle(self.vehicle)
        for item in items:
            try:
                if item.key == self.tracks_key:
                    if self._from_observer(item.source):
                        self._on_tracks(decode(item.payload, TrackList))
                else:
                    self._on_telemetry(self._parser.parse(item.payload))
            except ProtocolError as exc:
                self.counts["dropped"] += 1
                self.log.warning("dropped a sample on %s: %s", item.key, exc)

    def _pump_vehicle(self, vehicle: VehicleLink) -> None:
        for group in vehicle.poll():
            try:
                self._on_telemetry(group)
            except ProtocolError as exc:
                self.counts["dropped"] += 1
                self.log.warning("dropped telemetry from %s: %s", vehicle.url, exc)

    def vehicle_lost(self) -> bool:
        """The vehicle link's heartbeat is lost (never, on Zenoh)."""
        return self.vehicle is not None and self.vehicle.heartbeat_lost()

    def _from_observer(self, source: str) -> bool:
        """Tracks only from the observer first seen (until it goes: forget_track_source)."""
        if self.track_source is None and source:
            self.track_source = source
            self.log.info("tracks from observer %s", source)
        if source and source == self.track_source:
            return True
        self.counts["foreign_tracks"] += 1
        if self.counts["foreign_tracks"] in (1, 10, 100, 1000):
            self.log.warning("dropped a track list from %s (observer: %s), %d so far",
                             source or "an unnamed publisher", self.track_source,
                             self.counts["foreign_tracks"])
        return False

    def forget_track_source(self) -> None:
        """The observer's token is gone: the next observer's tracks are believed."""
        if self.track_source is not None:
            self.log.info("observer %s gone: taking tracks from the next one", self.track_source)
        self.track_source = None
        self._believed_tracks = None  # a new observer's tracker numbers its own tracks

    def _on_tracks(self, tracks: TrackList) -> None:
        if tracks == self._believed_tracks:  # the same list again (sent twice): no news
            self.counts["track_repeats"] += 1
            return
        if self.limits is not None:
            clock = self._newest_tick if self.vehicle is None else None  # a vehicle's own clock
            why = implausible_tracks(self.limits[1], self._believed_tracks, tracks, clock)
            if why is not None:
                self.counts["implausible_tracks"] += 1
                raise ProtocolError(f"{why}: not believed")
        self._believed_tracks = tracks
        self.counts["tracks"] += 1
        self.tracks[tracks.tick] = tracks
        arrived = time.monotonic()
        if self.tracks_aged_by_stamp and tracks.stamp_ns:
            age = (time.time_ns() - tracks.stamp_ns) / 1e9
            arrived -= min(max(age, 0.0), TIME_JUMP)
        self._newest_tracks = (tracks, arrived)

    def _on_telemetry(self, messages: list[Any]) -> None:
        if any((m.get_srcSystem(), m.get_srcComponent()) != (self.system, 1) for m in messages):
            self.counts["foreign_telemetry"] += 1
            raise ProtocolError("telemetry from a system other than the UGV's autopilot")
        by_type = {m.get_type(): m for m in messages}
        if "COMMAND_ACK" in by_type:
            ack = by_type["COMMAND_ACK"]
            self._acks.append((int(ack.command), int(ack.result)))
            del self._acks[:-16]
        if "HEARTBEAT" in by_type:
            self._on_heartbeat(by_type["HEARTBEAT"])
        if "LOCAL_POSITION_NED" in by_type:
            position = by_type["LOCAL_POSITION_NED"]
            state = state_from(position, by_type.get("ATTITUDE"))
            tick = tick_of(position.time_boot_ms, self.dt)
            self._check_motion(tick, state)
            self._check_time(tick)
            if self._newest_tick == tick:
                self._believed = (tick, state)
            self.telemetry[tick] = (tick, state, time.monotonic())
            self.counts["telemetry"] += 1

    def _check_motion(self, tick: int, state: VehicleState) -> None:
        """Reject a frame the UGV cannot have made from the newest one believed: moved
        beyond its speed limit, or time run backwards within TIME_JUMP (a frame far
        behind is :meth:`_check_time`'s: world_sim may have restarted)."""
        last = self._believed
        if self.limits is None or last is None:
            return
        why = implausible_telemetry(self.limits[0], last, tick, state)
        if why is None and last[0] - TIME_JUMP / self.dt <= tick <= last[0] and (
                (tick, state) != last):
            why = f"telemetry tick {tick} after tick {last[0]}: time ran backwards"
        if why is not None:
            self.counts["implausible_telemetry"] += 1
            raise ProtocolError(f"{why}: not believed")

    def _check_time(self, tick: int) -> None:
        """Believe a frame within TIME_JUMP of the newest one believed, else reject it.

        Frames far *behind* it that run on contiguously (REANCHOR of them) mean the
        newest was the forgery (or world_sim restarted): their timeline is believed from
        then on, and frames stamped ahead of it are forgotten.
        """
        newest, bound = self._newest_tick, TIME_JUMP / self.dt
        if newest is None or abs(tick - newest) <= bound:
            self._newest_tick = tick if newest is None else max(newest, tick)
            self._rewind.clear()
            return
        if tick < newest:
            if not self._rewind or not 0 < tick - self._rewind[-1] <= bound:
                self._rewind.clear()
            self._rewind.append(tick)
            if len(self._rewind) >= REANCHOR:
                self.log.warning("telemetry runs on at tick %d, far behind tick %d: believing "
                                 "it (tick %d was not)", tick, newest, newest)
                for k in [k for k in self.telemetry if k > tick]:
                    del self.telemetry[k]
                self._newest_tick = tick
                self._believed_tracks = None  # the tracks' timeline starts again too
                self._rewind.clear()
                return
        self.counts["time_jumps"] += 1
        raise ProtocolError(f"telemetry tick {tick} is {abs(tick - newest) * self.dt:.1f} s "
                            f"from tick {newest} (bound {TIME_JUMP} s): not believed")

    def _on_heartbeat(self, heartbeat: Any) -> None:
        """Re-arm when the vehicle says it is disarmed while the planner drives it."""
        armed = bool(heartbeat.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
        now = time.monotonic()
        if armed or not self._want_armed or now < self._next_rearm:
            return
        self._next_rearm = now + REARM_EVERY
        self.counts["rearms"] += 1
        self.log.warning("the vehicle reports itself disarmed: sending ARM again (%d)",
                         self.counts["rearms"])
        self._command.put(self._tx.command_long(ARM_DISARM, (1.0,), self.system))
        if (ARM_DISARM, mavlink2.MAV_RESULT_DENIED) in self._acks[-4:]:
            self.log.error("the vehicle denies ARM: it follows another commander")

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

    def speak_as(self, system: int) -> None:
        """Send from MAVLink system ``system`` (a fleet planner's own:
        protocol.fleet_processes.planner_system) instead of PLANNER_SYSTEM."""
        self._tx = MavlinkWriter(system, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER)

    def sign_with(self, signing: Signing) -> None:
        """Sign every frame sent from now on, timestamps from the wall clock (they only
        order the frames for the receiver's replay check; the simulation never sees them)."""
        self._tx = MavlinkWriter(PLANNER_SYSTEM, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER,
                                 signing, signing_timestamp(time.time()))

    def send_setpoint(self, command: VelocityCommand) -> None:
        self.put_setpoint(self._tx.velocity_setpoint(command, self.system))
        self.counts["setpoints"] += 1

    def arm(self, stop: threading.Event, timeout: float) -> bool:
        """Send ARM until world_sim (the autopilot) ACKs it; False on stop or timeout."""
        deadline = time.monotonic() + timeout
        while not stop.is_set() and time.monotonic() < deadline:
            self._command.put(self._tx.command_long(ARM_DISARM, (1.0,), self.system))
            retry = time.monotonic() + 0.25
            while time.monotonic() < retry and not stop.is_set():
                self.pump(0.05)
                if (ARM_DISARM, mavlink2.MAV_RESULT_ACCEPTED) in self._acks:
                    self._want_armed = True
                    if self.vehicle is not None:
                        self._guided(stop)
                    return True
        if not stop.is_set():
            self.log.error("no COMMAND_ACK for ARM after %.0f s: is world_sim running?", timeout)
        return False

    def _guided(self, stop: threading.Event) -> None:
        """On a vehicle link, ask for GUIDED/OFFBOARD (DO_SET_MODE, PX4's OFFBOARD = 6, which
        world_sim also takes; ArduPilot Rover calls it 15) and log what the vehicle says."""
        flag = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        self._command.put(self._tx.command_long(SET_MODE, (flag, OFFBOARD), self.system))
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline and not stop.is_set():
            self.pump(0.05)
            results = [r for c, r in self._acks if c == SET_MODE]
            if results:
                if results[-1] != mavlink2.MAV_RESULT_ACCEPTED:
                    self.log.warning("the vehicle refused OFFBOARD/GUIDED (MAV_RESULT %d): set "
                                     "it from the ground station", results[-1])
                return
        self.log.warning("no COMMAND_ACK for DO_SET_MODE OFFBOARD within 1 s")

    def disarm(self) -> None:
        self._want_armed = False
        self._command.put(self._tx.command_long(ARM_DISARM, (0.0,), self.system))

    def close(self) -> None:
        self._subs.close()
        if self.vehicle is not None:
            self.vehicle.close()


class _LinkPublisher:
    """The Zenoh publisher's ``put`` onto a vehicle link."""

    def __init__(self, vehicle: VehicleLink) -> None:
        self.put = vehicle.send
