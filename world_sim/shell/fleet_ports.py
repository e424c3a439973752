"""One fleet vehicle's side of world_sim: its keys, its MAVLink ids, its autopilot.

Each UGV of a fleet is an autopilot of its own, as on a real site: its telemetry goes out
on ``ugv/<id>/mavlink/telemetry`` from system ``protocol.fleet_processes.ugv_system(i)``, its
setpoints and commands come in on ``ugv/<id>/mavlink/command`` and meet its own
:class:`~world_sim.shell.autopilot.Autopilot` (armed state, mode) and
:class:`~world_sim.shell.authority.Authority` (the first to arm it commands it; frames
from anyone else are dropped and counted as ``forged``). Each drone's pose goes out on
``uav/<id>/mavlink`` from system ``protocol.fleet_processes.uav_system(j)``. The frames are the
one-vehicle telemetry's (world_sim.shell.telemetry): HEARTBEAT at 1 Hz, LOCAL_POSITION_NED
+ ATTITUDE every frame in one payload, the setpoint in force echoed.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from protocol.keys import RunKeys
from protocol.links import CommandLink
from protocol.mavlink import MavlinkWriter
from protocol.messages import VehicleState, VelocityCommand
from protocol.scenario import Scenario
from world_sim.shell.authority import Authority
from world_sim.shell.autopilot import Autopilot
from world_sim.shell.intake import CommandIntake
from world_sim.shell.mavlink_out import DEFAULT_HOME, MavlinkOut

__all__ = ["DronePort", "UgvPort"]


def _publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                     express=True)


class UgvPort:
    """Fleet UGV ``vehicle`` (its one-vehicle scenario) as its autopilot: telemetry out,
    commands in; the subscriber is declared by :meth:`declare`."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, vehicle: Scenario, system: int,
                 log: logging.Logger, bell: threading.Event) -> None:
        self.keys, self.vehicle = keys, vehicle
        self.counts: dict[str, int] = {"dropped": 0, "setpoints": 0, "ignored": 0}
        self.authority = Authority(log, None)
        self.autopilot = Autopilot(vehicle, self.authority, log, self.counts, system)
        self._pub = _publisher(session, keys.ugv_telemetry)
        self._tx = MavlinkWriter(system, 1)
        links = MavlinkOut([], DEFAULT_HOME, vehicle.map.dt, log)
        self.intake = CommandIntake(self.autopilot, links, self, self.counts, log)  # type: ignore[arg-type]
        self.intake.inbox.on_put = bell.set
        self.command_link = CommandLink(vehicle)
        """Lockstep: links.command where the setpoint is consumed, as in-process."""
        self._session = session

    def declare(self) -> zenoh.Subscriber[None]:
        return self._session.declare_subscriber(self.keys.ugv_command,
                                                self.intake.inbox.callback)

    def publish(self, state: VehicleState, tick: int, t: float, heartbeat: bool) -> None:
        """Frame ``tick``'s telemetry (and a heartbeat when due)."""
        if heartbeat:
            mode = mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
            if self.autopilot.armed:
                mode |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
            self._pub.put(self._tx.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER, base_mode=mode))
        payload = self._tx.local_position(state, t) + self._tx.attitude(state, t)
        if self.intake.latest is not None:
            payload += self._tx.position_target(self.intake.latest)
        self._pub.put(payload)

    def reply(self, build: Callable[[MavlinkWriter], bytes]) -> None:
        """An answer of this autopilot (``build`` with its writer), on its telemetry key."""
        self._pub.put(build(self._tx))

    def deliver(self, command: VelocityCommand | None, tick: int, t: float
                ) -> VelocityCommand | None:
        """The setpoint that crossed ``links.command`` this frame (None: no newer one);
        a stop while the UGV holds, None while it is disarmed (it ignores setpoints)."""
        command = self.command_link.deliver(command, t if command is None else command.t)
        newest = self.command_link.feed.newest
        self.intake.latest = None if newest is None else newest[1]
        if self.autopilot.holding:
            return VelocityCommand(tick, t, 0.0, 0.0)
        return command if self.autopilot.armed else None


class DronePort:
    """Fleet drone ``keys.uav``'s pose on its MAVLink key."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, system: int) -> None:
        self._pub = _publisher(session, keys.uav_mavlink)
        self._tx = MavlinkWriter(system, 1)

    def publish(self, state: VehicleState, t: float, heartbeat: bool) -> None:
        if heartbeat:
            self._pub.put(self._tx.heartbeat(mavlink2.MAV_TYPE_QUADROTOR))
        self._pub.put(self._tx.local_position(state, t) + self._tx.attitude(state, t))
