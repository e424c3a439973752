"""The bridge as the UGV's commander: ARM, then one velocity setpoint per frame, on Zenoh.

It speaks to world_sim's autopilot exactly as ugv_planner does (COMMAND_LONG ARM_DISARM,
SET_POSITION_TARGET_LOCAL_NED on ``ugv/mavlink/command``), as another component of the
companion computer, so world_sim needs no DDS code and its commander rule applies: the
first to arm commands (world_sim.shell.authority). A run whose planner armed first denies
the bridge's ARM, and the bridge says so and exits. With the run's key
(``cosim-ros2 --mavlink-key``) every frame is MAVLink 2 signed, as the planner's are, so
a world_sim that obeys only signed frames obeys the bridge.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from protocol.keys import RunKeys
from protocol.mavlink import (
    ARM_DISARM,
    PLANNER_SYSTEM,
    UGV_SYSTEM,
    MavlinkParser,
    MavlinkWriter,
)
from protocol.messages import VelocityCommand
from protocol.signing import Signing, signing_timestamp

__all__ = ["BRIDGE_COMPONENT", "MavlinkCommander"]

BRIDGE_COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER2
"""MAVLink component of the bridge (ugv_planner is MAV_COMP_ID_ONBOARD_COMPUTER)."""
ARM_RETRY = 0.25


class MavlinkCommander:
    """ARM, setpoints and DISARM from the bridge's MAVLink identity; ACKs from telemetry."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, log: logging.Logger,
                 signing: Signing | None = None) -> None:
        self.log = log
        self._pub = session.declare_publisher(
            keys.ugv_command, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        # signing timestamps from the wall clock: they only order frames for the
        # receiver's replay check, the simulation never sees them
        self._tx = MavlinkWriter(PLANNER_SYSTEM, BRIDGE_COMPONENT, signing,
                                 signing_timestamp(time.time()))
        self._parser = MavlinkParser()
        self.arm_result: int | None = None
        """MAV_RESULT of the last ARM_DISARM ACK addressed to the bridge."""

    def on_telemetry(self, payload: bytes) -> None:
        """Note the ARM_DISARM ACKs addressed to the bridge (raises ProtocolError on garbage)."""
        for msg in self._parser.parse(payload):
            if (msg.get_type() == "COMMAND_ACK" and int(msg.command) == ARM_DISARM
                    and msg.get_srcSystem() == UGV_SYSTEM
                    and (msg.target_system, msg.target_component) == (PLANNER_SYSTEM,
                                                                      BRIDGE_COMPONENT)):
                self.arm_result = int(msg.result)

    def arm(self, pump: Callable[[float], None], stop: threading.Event, timeout: float
            ) -> bool:
        """Send ARM until world_sim ACKs it; False when denied, on stop or timeout."""
        deadline = time.monotonic() + timeout
        while not stop.is_set() and time.monotonic() < deadline:
            self._pub.put(self._tx.command_long(ARM_DISARM, (1.0,)))
            retry = time.monotonic() + ARM_RETRY
            while time.monotonic() < retry and self.arm_result is None:
                pump(0.05)
            if self.arm_result == mavlink2.MAV_RESULT_ACCEPTED:
                return True
            if self.arm_result is not None:
                self.log.error("world_sim denied ARM (MAV_RESULT %d): the UGV follows another "
                               "commander; start the run without ugv_planner "
                               "(cosim up --ros2 --commander ros2)", self.arm_result)
                return False
        if not stop.is_set():
            self.log.error("no COMMAND_ACK for ARM after %.0f s: is world_sim running?", timeout)
        return False

    def send(self, command: VelocityCommand) -> None:
        self._pub.put(self._tx.velocity_setpoint(command))

    def disarm(self) -> None:
        self._pub.put(self._tx.command_long(ARM_DISARM, (0.0,)))
