"""``world-sim --mavlink-out URL``: the UGV and the UAV as MAVLink vehicles on UDP/TCP links.

Each link (``udpout:127.0.0.1:14550`` for QGroundControl or MAVProxy, ``udpin:`` /
``tcpin:`` for a client that connects, ...) carries both vehicles, each with its own
sequence numbers: the UGV as system 1 (GROUND_ROVER), the UAV as system 2 (QUADROTOR),
component 1 (the autopilot) each. Streams, per vehicle, in simulation time: HEARTBEAT and
SYS_STATUS at 1 Hz, LOCAL_POSITION_NED, ATTITUDE and GLOBAL_POSITION_INT (from the
``--home`` geodetic origin) every frame; SET_MESSAGE_INTERVAL changes a stream's period
(rounded to frames) on the link it came on only, REQUEST_MESSAGE sends one at once to
whoever asked. Each link has its own schedule and its own sequence numbers, as each
MAVLink instance of an autopilot does, so one ground station cannot silence the streams
of a planner on another link. The frames are those of :mod:`protocol.mavlink`, as on
Zenoh. With a signing key (``--mavlink-key``) the vehicles sign what they send on the
links, so a ground station that holds the key can require it. Incoming messages go to
:class:`~world_sim.shell.autopilot.Autopilot` with a reply path back to their link.

pymavlink's ``mavutil`` opens the links (imported here only, for its process-wide side
effects: docs/stack-notes.md M1-M3; world_sim spawns nothing, so they are harmless).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from protocol.errors import CosimError
from protocol.mavlink import UAV_SYSTEM, UGV_SYSTEM, Home, MavlinkWriter, check_link_url
from protocol.messages import VehicleState, WorldTruth
from protocol.signing import Signing, signing_timestamp
from world_sim.shell.autopilot import Autopilot, Reply, StreamRequest, px4_custom_mode

__all__ = ["DEFAULT_HOME", "MavlinkOut", "parse_home"]

MAV = mavlink2
DEFAULT_HOME = Home(47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zurich), so ground stations show a familiar place."""
RECEIVE_MAX = 256
"""Messages read from one link per poll: a flood cannot starve the simulation loop."""
STREAMS = {MAV.MAVLINK_MSG_ID_HEARTBEAT: 1.0, MAV.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
           MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.0, MAV.MAVLINK_MSG_ID_ATTITUDE: 0.0,
           MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.0}
"""Message id -> default period (s; 0: every frame)."""
VEHICLES = {UGV_SYSTEM: MAV.MAV_TYPE_GROUND_ROVER, UAV_SYSTEM: MAV.MAV_TYPE_QUADROTOR}


def parse_home(text: str) -> Home:
    """``LAT,LON,ALT`` (deg, deg, m AMSL) as a :class:`Home`; ValueError names the problem."""
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{text!r} is not LAT,LON,ALT (deg, deg, m)") from None
    if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
        raise ValueError(f"{text!r}: latitude must be in (-90, 90), longitude in [-180, 180]")
    return Home(lat, lon, alt)


def _open(url: str) -> Any:
    from pymavlink import mavutil  # lazy: see the module docstring

    check_link_url(url)
    try:
        conn = mavutil.mavlink_connection(url, dialect="common", source_system=UGV_SYSTEM)
    except OSError as exc:
        raise CosimError(f"--mavlink-out {url}: {exc.strerror or exc}") from None
    conn.mav.robust_parsing = True
    return conn


class _Link:
    """One open link: a writer per vehicle, its stream schedule, the way back to it."""

    def __init__(self, conn: Any, signing: Signing | None = None) -> None:
        self.conn = conn
        stamp = signing_timestamp(time.time())
        self.tx = {system: MavlinkWriter(system, 1, signing, stamp) for system in VEHICLES}
        self.period = {(v, m): p for v in VEHICLES for m, p in STREAMS.items()}
        self.due: dict[tuple[int, int], float] = {}

        def reply(system: int, build: Callable[[MavlinkWriter], bytes]) -> None:
            conn.write(build(self.tx[system]))

        self.reply: Reply = reply


class MavlinkOut:
    """The links, each with its writers and stream schedule."""

    def __init__(self, urls: Sequence[str], home: Home, dt: float, log: logging.Logger,
                 signing: Signing | None = None) -> None:
        self.home, self.dt, self.log = home, dt, log
        self.urls = list(urls)
        self._links: list[_Link] = []
        try:
            for url in self.urls:
                self._links.append(_Link(_open(url), signing))
        except CosimError:
            self.close()
            raise
        self._idle_at = 0.0
        self.received = 0
        if self.urls:
            log.info("MAVLink vehicles on %s: UGV system %d (GROUND_ROVER), UAV system %d "
                     "(QUADROTOR), component 1", ", ".join(self.urls), UGV_SYSTEM, UAV_SYSTEM)

    def __bool__(self) -> bool:
        return bool(self._links)

    def receive(self) -> Iterator[tuple[Any, Reply]]:
        """Messages waiting on every link, each with the way back to its link."""
        for link in self._links:
            for _ in range(RECEIVE_MAX):
                msg = link.conn.recv_msg()
                if msg is None:
                    break
                if msg.get_type() == "BAD_DATA":
                    continue
                self.received += 1
                yield msg, link.reply

    def publish(self, truth: WorldTruth, autopilot: Autopilot) -> None:
        """One-off requests, then the streams due at ``truth.t`` on each link."""
        self._apply_requests(autopilot)
        for link in self._links:
            for system, state in ((UGV_SYSTEM, truth.ugv), (UAV_SYSTEM, truth.uav)):
                frames = b"".join(self._build(link, system, msg_id, state, truth.t, autopilot)
                                  for msg_id in STREAMS
                                  if self._is_due(link, system, msg_id, truth.t))
                if frames:
                    link.conn.write(frames)

    def idle(self, truth: WorldTruth, autopilot: Autopilot) -> None:
        """Before frame 0: every stream once per wall second, so a ground station (or a
        planner on ``udpin:``, which cannot send first) finds the vehicles and can arm."""
        now = time.monotonic()
        if not self._links or now < self._idle_at:
            return
        self._idle_at = now + 1.0
        self._apply_requests(autopilot)
        for link in self._links:
            for system, state in ((UGV_SYSTEM, truth.ugv), (UAV_SYSTEM, truth.uav)):
                link.conn.write(b"".join(self._build(link, system, msg_id, state, truth.t,
                                                     autopilot) for msg_id in STREAMS))

    def _apply_requests(self, autopilot: Autopilot) -> None:
        """Each request on the link it came from; one-offs answer whoever asked (a
        Zenoh request too, whose streams are every frame and stay so)."""
        for request in autopilot.take_requests():
            link = next((k for k in self._links if k.reply is request.reply), None)
            if request.interval is None:
                self._one_off(link, request)
            elif link is not None and (key := (request.vehicle, request.message)) in link.period:
                link.period[key] = (STREAMS[request.message] if request.interval == 0.0
                                    else request.interval)
                link.due.pop(key, None)

    def _one_off(self, link: _Link | None, request: StreamRequest) -> None:
        msg_id = request.message
        if msg_id == MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            request.reply(request.vehicle, lambda w: w.autopilot_version())
        elif msg_id == MAV.MAVLINK_MSG_ID_HOME_POSITION:
            request.reply(request.vehicle, lambda w: w.home_position(self.home))
        elif link is not None and msg_id in STREAMS:
            link.due[request.vehicle, msg_id] = -1.0  # the next frame sends it

    def _is_due(self, link: _Link, system: int, msg_id: int, t: float) -> bool:
        period = link.period[system, msg_id]
        due = link.due.get((system, msg_id), -1.0)
        if period < 0.0 or t + 1e-9 < due:
            return False
        link.due[system, msg_id] = t + max(period, self.dt) - self.dt / 2
        return True

    def _build(self, link: _Link, system: int, msg_id: int, state: VehicleState, t: float,
               autopilot: Autopilot) -> bytes:
        tx = link.tx[system]
        if msg_id == MAV.MAVLINK_MSG_ID_HEARTBEAT:
            return self._heartbeat(tx, system, autopilot)
        if msg_id == MAV.MAVLINK_MSG_ID_SYS_STATUS:
            return tx.sys_status()
        if msg_id == MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            return tx.local_position(state, t)
        if msg_id == MAV.MAVLINK_MSG_ID_ATTITUDE:
            return tx.attitude(state, t)
        return tx.global_position(state, t, self.home)

    def _heartbeat(self, tx: MavlinkWriter, system: int, autopilot: Autopilot) -> bytes:
        base = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if system == UAV_SYSTEM:  # always flying its scenario
            return tx.heartbeat(VEHICLES[system], base_mode=base | (
                MAV.MAV_MODE_FLAG_SAFETY_ARMED | MAV.MAV_MODE_FLAG_AUTO_ENABLED))
        if not autopilot.holding:
            base |= MAV.MAV_MODE_FLAG_GUIDED_ENABLED
        if autopilot.armed:
            base |= MAV.MAV_MODE_FLAG_SAFETY_ARMED
        return tx.heartbeat(VEHICLES[system], base_mode=base,
                            custom_mode=px4_custom_mode(autopilot.mode))

    def close(self) -> None:
        for link in self._links:
            link.conn.close()
        self._links.clear()
