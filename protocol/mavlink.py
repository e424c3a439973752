"""MAVLink 2 frames for vehicle telemetry and commands, on pymavlink's ``common`` dialect.

Building a frame is separate from sending it (pymavlink's ``*_encode(...).pack(mav)``):
every builder returns ``bytes`` that a shell puts on a Zenoh key, a UDP socket or a
``.tlog``. Parsing turns bytes back into pymavlink messages and rejects garbage, bad CRCs
and truncated frames with :class:`~protocol.errors.ProtocolError`.

Simulation time travels as ``time_boot_ms`` (= round(t * 1000)), which is how a setpoint
is correlated with the frame it answers. MAVLink carries float32: :func:`as_received`
rounds a state the way the wire does, so in-process runs see exactly what processes see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from protocol.errors import ProtocolError
from protocol.messages import VehicleState, VelocityCommand

__all__ = [
    "FRAMES_PER_PAYLOAD",
    "FRAME_MAX",
    "PAYLOAD_MAX",
    "VELOCITY_ONLY",
    "CommandAck",
    "MavlinkParser",
    "MavlinkWriter",
    "as_received",
    "as_received_command",
    "command_from",
    "state_from",
    "tick_of",
    "time_boot_ms",
    "velocity_command_from",
]

mav = mavlink2
VELOCITY_ONLY = 0b110111000111
"""type_mask of SET_POSITION_TARGET_LOCAL_NED: use vx, vy, vz; ignore position, accel, yaw."""
UGV_SYSTEM = 1
UAV_SYSTEM = 2
PLANNER_SYSTEM = 255 - 10
FRAME_MAX = 280
"""Bytes of the largest MAVLink 2 frame (255-byte payload, header, CRC, signature)."""
FRAMES_PER_PAYLOAD = 8
"""Frames one Zenoh payload may carry (world_sim sends at most 3 together)."""
PAYLOAD_MAX = FRAME_MAX * FRAMES_PER_PAYLOAD
"""Bytes of the largest MAVLink payload accepted: bigger is rejected before parsing."""


def time_boot_ms(t: float) -> int:
    """Simulation time (s) as MAVLink ``time_boot_ms`` (uint32)."""
    return int(round(t * 1000.0)) & 0xFFFFFFFF


def tick_of(time_ms: int, dt: float) -> int:
    """The frame index a ``time_boot_ms`` stamp belongs to."""
    return int(round(time_ms / (dt * 1000.0)))


def _f32(value: float) -> float:
    return float(np.float32(value))


def as_received(state: VehicleState) -> VehicleState:
    """``state`` after a LOCAL_POSITION_NED + ATTITUDE round trip (float32 fields)."""
    return VehicleState(_f32(state.x), _f32(state.y), _f32(state.z), _f32(state.vx),
                        _f32(state.vy), _f32(state.vz), _f32(state.yaw))


def as_received_command(cmd: VelocityCommand) -> VelocityCommand:
    """``cmd`` after a SET_POSITION_TARGET_LOCAL_NED round trip (float32 velocities)."""
    return VelocityCommand(cmd.tick, time_boot_ms(cmd.t) / 1000.0, _f32(cmd.vx), _f32(cmd.vy),
                           _f32(cmd.vz))


@dataclass(frozen=True, slots=True)
class CommandAck:
    """A COMMAND_ACK: which command, and MAV_RESULT."""

    command: int
    result: int


class MavlinkWriter:
    """Builds frames as one MAVLink system/component, with its own sequence number.

    ``pack()`` alone leaves ``seq`` at 0 (docs/stack-notes.md, M4); this class counts it, so a
    receiver can detect loss the MAVLink way.
    """

    def __init__(self, system: int, component: int) -> None:
        self._mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)

    def _pack(self, msg: Any) -> bytes:
        frame: bytes = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return frame

    def heartbeat(self, mav_type: int, state: int = mavlink2.MAV_STATE_ACTIVE,
                  base_mode: int = 0, custom_mode: int = 0) -> bytes:
        return self._pack(self._mav.heartbeat_encode(
            mav_type, mavlink2.MAV_AUTOPILOT_GENERIC, base_mode, custom_mode, state))

    def local_position(self, state: VehicleState, t: float) -> bytes:
        return self._pack(self._mav.local_position_ned_encode(
            time_boot_ms(t), state.x, state.y, state.z, state.vx, state.vy, state.vz))

    def attitude(self, state: VehicleState, t: float) -> bytes:
        return self._pack(self._mav.attitude_encode(time_boot_ms(t), 0.0, 0.0, state.yaw,
                                                    0.0, 0.0, 0.0))

    def velocity_setpoint(self, cmd: VelocityCommand, target_system: int = UGV_SYSTEM,
                          target_component: int = 1) -> bytes:
        return self._pack(self._mav.set_position_target_local_ned_encode(
            time_boot_ms(cmd.t), target_system, target_component, mavlink2.MAV_FRAME_LOCAL_NED,
            VELOCITY_ONLY, 0.0, 0.0, 0.0, cmd.vx, cmd.vy, cmd.vz, 0.0, 0.0, 0.0, 0.0, 0.0))

    def position_target(self, cmd: VelocityCommand) -> bytes:
        """POSITION_TARGET_LOCAL_NED: the autopilot's echo of the setpoint in force."""
        return self._pack(self._mav.position_target_local_ned_encode(
            time_boot_ms(cmd.t), mavlink2.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, 0.0, 0.0, 0.0,
            cmd.vx, cmd.vy, cmd.vz, 0.0, 0.0, 0.0, 0.0, 0.0))

    def command_long(self, command: int, params: tuple[float, ...] = (),
                     target_system: int = UGV_SYSTEM, target_component: int = 1) -> bytes:
        if len(params) > 7:
            raise ProtocolError(f"params: COMMAND_LONG takes at most 7, got {len(params)}")
        p = (*params, *([0.0] * (7 - len(params))))
        return self._pack(self._mav.command_long_encode(target_system, target_component,
                                                        command, 0, *p))

    def command_ack(self, command: int, result: int, target_system: int = 0,
                    target_component: int = 0) -> bytes:
        return self._pack(self._mav.command_ack_encode(command, result, 0, 0, target_system,
                                                       target_component))


class MavlinkParser:
    """Turns one payload (one or more whole frames) into pymavlink messages.

    A payload that holds garbage, a frame with a bad CRC, or a truncated frame raises
    :class:`ProtocolError`; the parser is then reset so the next payload starts clean.
    """

    def __init__(self) -> None:
        self._mav = mavlink2.MAVLink(None)
        self._mav.robust_parsing = True

    def parse(self, data: bytes | bytearray | memoryview) -> list[Any]:
        if len(data) > PAYLOAD_MAX:
            raise ProtocolError(f"mavlink: payload of {len(data)} bytes exceeds {PAYLOAD_MAX} "
                                f"({FRAMES_PER_PAYLOAD} frames of at most {FRAME_MAX})")
        payload = bytes(data)
        if not payload:
            raise ProtocolError("mavlink: empty payload")
        try:
            messages = self._mav.parse_buffer(payload) or []
        except mavlink2.MAVError as exc:  # pragma: no cover - robust mode reports bad_data
            self._reset()
            raise ProtocolError(f"mavlink: {exc}") from None
        for msg in messages:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self._reset()
                raise ProtocolError(f"mavlink: bad data ({msg.reason})")
            if kind.startswith("UNKNOWN_"):  # not in the dialect: its CRC cannot be checked
                self._reset()
                raise ProtocolError(f"mavlink: message id {kind[8:]} is not in the common dialect")
        if self._mav.buf_len() > 0 or not messages:
            self._reset()
            raise ProtocolError(f"mavlink: truncated frame in a {len(payload)}-byte payload")
        if len(messages) > FRAMES_PER_PAYLOAD:
            raise ProtocolError(f"mavlink: {len(messages)} frames in one payload (at most "
                                f"{FRAMES_PER_PAYLOAD})")
        return list(messages)

    def _reset(self) -> None:
        self._mav = mavlink2.MAVLink(None)
        self._mav.robust_parsing = True


def state_from(position: Any, attitude: Any | None = None) -> VehicleState:
    """A :class:`VehicleState` from LOCAL_POSITION_NED (and ATTITUDE for the yaw)."""
    if position.get_type() != "LOCAL_POSITION_NED":
        raise ProtocolError(f"mavlink: expected LOCAL_POSITION_NED, got {position.get_type()}")
    yaw = float(attitude.yaw) if attitude is not None else 0.0
    values = (position.x, position.y, position.z, position.vx, position.vy, position.vz, yaw)
    if not all(math.isfinite(v) for v in values):
        raise ProtocolError("mavlink: LOCAL_POSITION_NED holds a non-finite value")
    return VehicleState(*(float(v) for v in values))


def velocity_command_from(msg: Any, dt: float) -> VelocityCommand:
    """A :class:`VelocityCommand` from SET_POSITION_TARGET_LOCAL_NED (velocity only)."""
    if msg.get_type() != "SET_POSITION_TARGET_LOCAL_NED":
        raise ProtocolError(f"mavlink: expected SET_POSITION_TARGET_LOCAL_NED, got "
                            f"{msg.get_type()}")
    if msg.type_mask != VELOCITY_ONLY:
        raise ProtocolError(f"mavlink: type_mask {msg.type_mask:#06x} is not velocity-only "
                            f"({VELOCITY_ONLY:#06x})")
    if msg.coordinate_frame != mavlink2.MAV_FRAME_LOCAL_NED:
        raise ProtocolError(f"mavlink: coordinate_frame {msg.coordinate_frame} is not LOCAL_NED")
    values = (float(msg.vx), float(msg.vy), float(msg.vz))
    if not all(math.isfinite(v) for v in values):
        raise ProtocolError("mavlink: setpoint velocity is not finite")
    return VelocityCommand(tick_of(msg.time_boot_ms, dt), msg.time_boot_ms / 1000.0, *values)


def command_from(msg: Any) -> tuple[int, tuple[float, ...]]:
    """(command id, 7 params) of a COMMAND_LONG."""
    if msg.get_type() != "COMMAND_LONG":
        raise ProtocolError(f"mavlink: expected COMMAND_LONG, got {msg.get_type()}")
    return int(msg.command), (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                              msg.param6, msg.param7)
