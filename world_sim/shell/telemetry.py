"""What world_sim puts on the wire each frame: truth (msgpack) and MAVLink telemetry.

The UGV speaks as a ground rover (system 1), the UAV as a quadrotor (system 2), each
with HEARTBEAT at 1 Hz and LOCAL_POSITION_NED + ATTITUDE every frame, sent as one
payload so a receiver gets pose and heading of the same instant. The UGV also echoes
the setpoint in force (POSITION_TARGET_LOCAL_NED) and answers COMMAND_LONG with
COMMAND_ACK. Telemetry goes out before truth, so a consumer that has frame k's truth
almost always has its telemetry too (in lockstep world_sim yields the CPU between the
two, so their consumers run before the truth's). In realtime mode the UGV's per-frame
telemetry and the drone's pose go through ``links.telemetry`` and ``links.uav_pose`` on this, their
sending side (protocol/shell/link_shim.py); heartbeats and ACKs go straight.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.mavlink import UAV_SYSTEM, UGV_SYSTEM, MavlinkWriter
from protocol.messages import VelocityCommand, WorldEvent, WorldTruth
from protocol.scenario import Scenario
from protocol.shell.link_shim import shim_put

__all__ = ["Telemetry"]


class Telemetry:
    """Publishers of world_sim, declared once."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, scenario: Scenario,
                 yield_before_truth: bool = False) -> None:
        self.yield_before_truth = yield_before_truth
        """Give the CPU away (``sched_yield``) between the frame's telemetry and its
        truth (world_sim sets it in lockstep, see there)."""
        block = zenoh.CongestionControl.BLOCK

        def publisher(key: str) -> zenoh.Publisher:
            return session.declare_publisher(key, congestion_control=block, express=True)

        self._truth = publisher(keys.world_truth)
        self._events = publisher(keys.world_events)
        self._ugv = publisher(keys.ugv_telemetry)
        self._uav = publisher(keys.uav_mavlink)
        self._ugv_tx = MavlinkWriter(UGV_SYSTEM, 1)
        self._uav_tx = MavlinkWriter(UAV_SYSTEM, 1)
        self._heartbeat_every = max(1, round(1.0 / scenario.map.dt))
        self._ugv_state, ugv_shim = shim_put(scenario, "telemetry", self._ugv.put)
        self._uav_pose, uav_shim = shim_put(scenario, "uav_pose", self._uav.put)
        self._shims = [s for s in (ugv_shim, uav_shim) if s is not None]

    def publish(self, truth: WorldTruth, setpoint: VelocityCommand | None, armed: bool) -> None:
        if truth.tick % self._heartbeat_every == 0:
            mode = mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
            if armed:
                mode |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
            self._ugv.put(self._ugv_tx.heartbeat(mavlink2.MAV_TYPE_GROUND_ROVER, base_mode=mode))
            self._uav.put(self._uav_tx.heartbeat(mavlink2.MAV_TYPE_QUADROTOR))
        self._uav_pose(self._uav_tx.local_position(truth.uav, truth.t)
                       + self._uav_tx.attitude(truth.uav, truth.t))
        ugv = (self._ugv_tx.local_position(truth.ugv, truth.t)
               + self._ugv_tx.attitude(truth.ugv, truth.t))
        if setpoint is not None:
            ugv += self._ugv_tx.position_target(setpoint)
        self._ugv_state(ugv)
        payload = encode(truth)
        if self.yield_before_truth:
            os.sched_yield()
        self._truth.put(payload)

    def link_counts(self) -> dict[str, int]:
        """``links_<telemetry|uav_pose>_*`` of the realtime sending side (else none)."""
        return {k: v for shim in self._shims for k, v in shim.summary().items()}

    def close(self) -> None:
        """Stop the links' sending side (what is in flight is not delivered)."""
        for shim in self._shims:
            shim.close()

    def publish_event(self, event: WorldEvent) -> None:
        self._events.put(encode(event))

    def reply(self, build: Callable[[MavlinkWriter], bytes]) -> None:
        """An answer of the UGV's autopilot (``build`` with its writer) on the telemetry key."""
        self._ugv.put(build(self._ugv_tx))
