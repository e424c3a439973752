"""MAVLink 2 frames for vehicle telemetry and commands, on pymavlink's ``common`` dialect.

Building a frame is separate from sending it (pymavlink's ``*_encode(...).pack(mav)``):
every builder returns ``bytes`` that a shell puts on a Zenoh key, a UDP socket or a
``.tlog``. Parsing turns bytes back into pymavlink messages and rejects garbage, bad CRCs
and truncated frames with :class:`~protocol.errors.ProtocolError`.

The frames of every frame (the drone's pose, the setpoint, its echo) are packed, and any
payload of whole fixed-layout frames is parsed, without pymavlink's per-byte Python CRC
or per-message objects on the way (:mod:`protocol.codec_mavlink`, bit-exact with
pymavlink, which still parses whatever that route declines).

Simulation time travels as ``time_boot_ms`` (= round(t * 1000)), which is how a setpoint
is correlated with the frame it answers. MAVLink carries float32: :func:`as_received`
rounds a state the way the wire does, so in-process runs see exactly what processes see.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from protocol.codec import builder
from protocol.codec_mavlink import layout, pack_frame, unpack_frames
from protocol.errors import ProtocolError
from protocol.messages import VehicleState, VelocityCommand
from protocol.signing import Signing

__all__ = [
    "ARM_DISARM",
    "FRAMES_PER_PAYLOAD",
    "FRAME_MAX",
    "PAYLOAD_MAX",
    "UAV_SYSTEM",
    "UGV_SYSTEM",
    "VELOCITY_ONLY",
    "Home",
    "MavlinkParser",
    "MavlinkWriter",
    "as_received",
    "as_received_command",
    "check_link_url",
    "check_param",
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
"""MAVLink system id of the UGV (a GROUND_ROVER, component 1) on Zenoh and on the wire."""
UAV_SYSTEM = 2
"""MAVLink system id of the UAV (a QUADROTOR, component 1)."""
PLANNER_SYSTEM = 255 - 10
ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
"""COMMAND_LONG that arms (param1 = 1) or disarms (0) a vehicle: 400."""
IGNORE_POSITION = 0b000000111
IGNORE_VELOCITY_XY = 0b000011000
IGNORE_ACCELERATION = 0b111000000
SETPOINT_TYPES = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT")
GLOBAL_FRAMES = frozenset((
    mavlink2.MAV_FRAME_GLOBAL_INT, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, mavlink2.MAV_FRAME_GLOBAL,
    mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT))
EARTH_RADIUS = 6378137.0
"""WGS-84 equatorial radius (m), for the flat-earth local-to-geodetic conversion."""
LINK_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
FRAME_MAX = 280
"""Bytes of the largest MAVLink 2 frame (255-byte payload, header, CRC, signature)."""
FRAMES_PER_PAYLOAD = 8
"""Frames one Zenoh payload may carry (world_sim sends at most 3 together)."""
PAYLOAD_MAX = FRAME_MAX * FRAMES_PER_PAYLOAD
"""Bytes of the largest MAVLink payload accepted: bigger is rejected before parsing."""


def _layout(msg_id: int) -> Any:
    form = layout(msg_id)
    if form is None:  # pragma: no cover - a pymavlink without the fixed layout
        raise ImportError(f"pymavlink: message {msg_id} has no fixed layout")
    return form


LOCAL_POSITION = _layout(mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
ATTITUDE = _layout(mavlink2.MAVLINK_MSG_ID_ATTITUDE)
SET_POSITION_TARGET = _layout(mavlink2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED)
POSITION_TARGET = _layout(mavlink2.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED)


def time_boot_ms(t: float) -> int:
    """Simulation time (s) as MAVLink ``time_boot_ms`` (uint32)."""
    return int(round(t * 1000.0)) & 0xFFFFFFFF


def tick_of(time_ms: int, dt: float) -> int:
    """The frame index a ``time_boot_ms`` stamp belongs to."""
    return int(round(time_ms / (dt * 1000.0)))


def _f32(value: float) -> float:
    return float(np.float32(value))


_FLOAT32_STATE = struct.Struct("<7f")
_FLOAT32_VELOCITY = struct.Struct("<3f")
_vehicle_state = builder(VehicleState)


def as_received(state: VehicleState) -> VehicleState:
    """``state`` after a LOCAL_POSITION_NED + ATTITUDE round trip (float32 fields).

    Packed as the wire packs them, all seven at once: the C cast to float that numpy's
    float32 makes too (the same bits, NaN and signed zeros included), in two calls instead
    of seven scalar conversions. A field beyond float32's range (the wire cannot carry it
    either) takes numpy's conversion."""
    values = (state.x, state.y, state.z, state.vx, state.vy, state.vz, state.yaw)
    try:
        received: VehicleState = _vehicle_state(
            *_FLOAT32_STATE.unpack(_FLOAT32_STATE.pack(*values)))
    except OverflowError:
        return VehicleState(*map(_f32, values))
    return received


def as_received_command(cmd: VelocityCommand) -> VelocityCommand:
    """``cmd`` after a SET_POSITION_TARGET_LOCAL_NED round trip (float32 velocities)."""
    try:
        vx, vy, vz = _FLOAT32_VELOCITY.unpack(_FLOAT32_VELOCITY.pack(cmd.vx, cmd.vy, cmd.vz))
    except OverflowError:
        vx, vy, vz = _f32(cmd.vx), _f32(cmd.vy), _f32(cmd.vz)
    return VelocityCommand(cmd.tick, time_boot_ms(cmd.t) / 1000.0, vx, vy, vz)


class MavlinkWriter:
    """Builds frames as one MAVLink system/component, with its own sequence number.

    ``pack()`` alone leaves ``seq`` at 0 (docs/stack-notes.md, M4); this class counts it, so a
    receiver can detect loss the MAVLink way. With ``signing`` every frame is signed
    (protocol.signing), its timestamps counting up from ``timestamp`` (the shell's wall
    clock, :func:`protocol.signing.signing_timestamp`) by one per frame.
    """

    def __init__(self, system: int, component: int, signing: Signing | None = None,
                 timestamp: int = 0) -> None:
        self._mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
        if signing is not None:
            self._mav.signing.secret_key = signing.key
            self._mav.signing.link_id = signing.link_id
            self._mav.signing.sign_outgoing = True
            self._mav.signing.timestamp = timestamp

    def _pack(self, msg: Any) -> bytes:
        frame: bytes = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return frame

    def _pack_fast(self, form: Any, values: tuple[Any, ...]) -> bytes:
        """:meth:`_pack` of a fixed-layout message from its wire-order values, with no
        pymavlink message object (the frames of every frame: protocol.codec_mavlink)."""
        frame = pack_frame(self._mav, form, values)
        self._mav.seq = (self._mav.seq + 1) % 256
        return frame

    def heartbeat(self, mav_type: int, state: int = mavlink2.MAV_STATE_ACTIVE,
                  base_mode: int = 0, custom_mode: int = 0) -> bytes:
        return self._pack(self._mav.heartbeat_encode(
            type=mav_type, autopilot=mavlink2.MAV_AUTOPILOT_GENERIC, base_mode=base_mode,
            custom_mode=custom_mode, system_status=state))

    def local_position(self, state: VehicleState, t: float) -> bytes:
        return self._pack_fast(LOCAL_POSITION, (time_boot_ms(t), state.x, state.y, state.z,
                                                state.vx, state.vy, state.vz))

    def attitude(self, state: VehicleState, t: float) -> bytes:
        return self._pack_fast(ATTITUDE, (time_boot_ms(t), 0.0, 0.0, state.yaw, 0.0, 0.0,
                                          0.0))

    def velocity_setpoint(self, cmd: VelocityCommand, target_system: int = UGV_SYSTEM,
                          target_component: int = 1) -> bytes:
        return self._pack_fast(SET_POSITION_TARGET, (
            time_boot_ms(cmd.t), 0.0, 0.0, 0.0, cmd.vx, cmd.vy, cmd.vz, 0.0, 0.0, 0.0, 0.0,
            0.0, VELOCITY_ONLY, target_system, target_component, mavlink2.MAV_FRAME_LOCAL_NED))

    def position_target(self, cmd: VelocityCommand) -> bytes:
        """POSITION_TARGET_LOCAL_NED: the autopilot's echo of the setpoint in force."""
        return self._pack_fast(POSITION_TARGET, (
            time_boot_ms(cmd.t), 0.0, 0.0, 0.0, cmd.vx, cmd.vy, cmd.vz, 0.0, 0.0, 0.0, 0.0,
            0.0, VELOCITY_ONLY, mavlink2.MAV_FRAME_LOCAL_NED))

    def command_long(self, command: int, params: tuple[float, ...] = (),
                     target_system: int = UGV_SYSTEM, target_component: int = 1) -> bytes:
        if len(params) > 7:
            raise ProtocolError(f"params: COMMAND_LONG takes at most 7, got {len(params)}")
        p = (*params, *([0.0] * (7 - len(params))))
        return self._pack(self._mav.command_long_encode(
            target_system=target_system, target_component=target_component, command=command,
            confirmation=0, **{f"param{i + 1}": value for i, value in enumerate(p)}))

    def command_ack(self, command: int, result: int, target_system: int = 0,
                    target_component: int = 0) -> bytes:
        return self._pack(self._mav.command_ack_encode(
            command=command, result=result, progress=0, result_param2=0,
            target_system=target_system, target_component=target_component))

    def global_position(self, state: VehicleState, t: float, home: Home) -> bytes:
        """GLOBAL_POSITION_INT of local NED ``state`` placed at ``home``."""
        lat, lon, alt = home.to_global(state.x, state.y, state.z)
        heading = round(math.degrees(state.yaw) % 360.0 * 100.0) % 36000
        return self._pack(self._mav.global_position_int_encode(
            time_boot_ms=time_boot_ms(t), lat=lat, lon=lon, alt=alt,
            relative_alt=round(-state.z * 1000.0), vx=_cm(state.vx), vy=_cm(state.vy),
            vz=_cm(state.vz), hdg=heading))

    def sys_status(self, voltage_mv: int = 12600, remaining: int = 100) -> bytes:
        sensors = 0  # a simulated body has no sensors to report
        return self._pack(self._mav.sys_status_encode(
            onboard_control_sensors_present=sensors, onboard_control_sensors_enabled=sensors,
            onboard_control_sensors_health=sensors, load=0, voltage_battery=voltage_mv,
            current_battery=-1, battery_remaining=remaining, drop_rate_comm=0, errors_comm=0,
            errors_count1=0, errors_count2=0, errors_count3=0, errors_count4=0))

    def statustext(self, text: str, severity: int = mavlink2.MAV_SEVERITY_WARNING) -> bytes:
        return self._pack(self._mav.statustext_encode(severity=severity,
                                                      text=text[:50].encode()))

    def param_value(self, name: str, value: float, count: int, index: int) -> bytes:
        return self._pack(self._mav.param_value_encode(
            param_id=name.encode()[:16], param_value=value,
            param_type=mavlink2.MAV_PARAM_TYPE_REAL32, param_count=count, param_index=index))

    def autopilot_version(self) -> bytes:
        caps = (mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT)
        return self._pack(self._mav.autopilot_version_encode(
            capabilities=caps, flight_sw_version=0, middleware_sw_version=0, os_sw_version=0,
            board_version=0, flight_custom_version=b"\0" * 8,
            middleware_custom_version=b"\0" * 8, os_custom_version=b"\0" * 8, vendor_id=0,
            product_id=0, uid=0))

    def home_position(self, home: Home) -> bytes:
        lat, lon, alt = home.to_global(0.0, 0.0, 0.0)
        return self._pack(self._mav.home_position_encode(
            latitude=lat, longitude=lon, altitude=alt, x=0.0, y=0.0, z=0.0,
            q=[1.0, 0.0, 0.0, 0.0], approach_x=0.0, approach_y=0.0, approach_z=0.0))


def _cm(v: float) -> int:
    """A velocity (m/s) as GLOBAL_POSITION_INT's int16 cm/s, clipped."""
    return max(-32768, min(32767, round(v * 100.0)))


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
        fast = unpack_frames(payload)  # whole frames of fixed layout, CRC in C
        if fast is not None and len(fast) <= FRAMES_PER_PAYLOAD:
            return fast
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


def velocity_command_from(msg: Any, dt: float, speed_limit: float = math.inf
                          ) -> VelocityCommand:
    """A :class:`VelocityCommand` from SET_POSITION_TARGET_LOCAL_NED or _GLOBAL_INT.

    Any type_mask whose vx and vy are used and whose position and acceleration are
    ignored is a velocity setpoint (the yaw, yaw-rate and force bits do not matter:
    MAVSDK sends 0x09C7, this project 0x0DC7); an ignored vz is 0. Position- or
    acceleration-only masks, or masks that also set a position, are rejected: a rover
    that drove their velocity part would not do what the sender asked. So is a speed
    above ``speed_limit`` (m/s): no planner asks for 1e30 m/s, so it is an attack or a bug.
    """
    kind = msg.get_type()
    if kind not in SETPOINT_TYPES:
        raise ProtocolError(f"mavlink: expected {' or '.join(SETPOINT_TYPES)}, got {kind}")
    mask = int(msg.type_mask)
    if mask & IGNORE_VELOCITY_XY or mask & IGNORE_POSITION != IGNORE_POSITION or (
            mask & IGNORE_ACCELERATION != IGNORE_ACCELERATION):
        raise ProtocolError(f"mavlink: type_mask {mask:#06x} is not a velocity setpoint "
                            f"(velocity {_used(mask, 3)}, position {_used(mask, 0)}, "
                            f"acceleration {_used(mask, 6)}; only velocity may be used)")
    frame = int(msg.coordinate_frame)
    if (frame not in GLOBAL_FRAMES) if kind.endswith("GLOBAL_INT") else (
            frame != mavlink2.MAV_FRAME_LOCAL_NED):
        raise ProtocolError(f"mavlink: coordinate_frame {frame} is not "
                            f"{'a global frame' if kind.endswith('GLOBAL_INT') else 'LOCAL_NED'}")
    vz = 0.0 if mask & 0b100000 else float(msg.vz)
    values = (float(msg.vx), float(msg.vy), vz)
    if not all(math.isfinite(v) for v in values):
        raise ProtocolError("mavlink: setpoint velocity is not finite")
    if math.hypot(*values) > speed_limit:
        raise ProtocolError(f"mavlink: setpoint speed {math.hypot(*values):.3g} m/s exceeds "
                            f"the limit of {speed_limit:g} m/s")
    return VelocityCommand(tick_of(msg.time_boot_ms, dt), msg.time_boot_ms / 1000.0, *values)


def _used(mask: int, first_bit: int) -> str:
    """How many of the three fields from ``first_bit`` a type_mask uses, in words."""
    used = sum(not mask & (1 << (first_bit + i)) for i in range(3))
    return {0: "ignored", 3: "used"}.get(used, f"{used} of 3 used")


def check_param(msg: Any, index: int, low: float, high: float, integral: bool = True,
                what: str = "") -> float:
    """``param<index>`` of a COMMAND_LONG / COMMAND_INT when it is finite, in [low, high]
    and (``integral``) a whole number, else ProtocolError naming the field and the value.

    Checked before the value is used: ``int(nan)`` raises ValueError, and a command id
    or mode taken from an infinity or 1e30 would mean nothing.
    """
    value = float(getattr(msg, f"param{index}"))
    field = f"{msg.get_type()} {int(msg.command)} param{index}"
    if not math.isfinite(value):
        raise ProtocolError(f"mavlink: {field}: {value!r} is not finite ({what or 'a number'})")
    if not low <= value <= high or (integral and value != math.floor(value)):
        kind = "a whole number" if integral else "a value"
        raise ProtocolError(f"mavlink: {field}: {value!r} is not {kind} in "
                            f"[{low:g}, {high:g}] ({what or 'its range'})")
    return value


def command_from(msg: Any) -> tuple[int, tuple[float, ...]]:
    """(command id, 7 params) of a COMMAND_LONG."""
    if msg.get_type() != "COMMAND_LONG":
        raise ProtocolError(f"mavlink: expected COMMAND_LONG, got {msg.get_type()}")
    return int(msg.command), (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                              msg.param6, msg.param7)


@dataclass(frozen=True, slots=True)
class Home:
    """Geodetic origin of the map's local NED frame (deg, deg, m above mean sea level)."""

    lat: float
    lon: float
    alt: float

    def to_global(self, x: float, y: float, z: float) -> tuple[int, int, int]:
        """(lat, lon in 1e-7 deg, alt in mm) of local NED (x, y, z): flat earth, which
        is within a millimetre over a few hundred metres."""
        lat = self.lat + math.degrees(x / EARTH_RADIUS)
        lon = self.lon + math.degrees(y / (EARTH_RADIUS * math.cos(math.radians(self.lat))))
        return round(lat * 1e7), round(lon * 1e7), round((self.alt - z) * 1000.0)


def check_link_url(url: str) -> str:
    """``url`` when it is a MAVLink link pymavlink can open, else ProtocolError (one line).

    ``udpin:HOST:PORT``, ``udpout:``, ``udp:``, ``udpbcast:``, ``tcp:``, ``tcpin:`` with a
    port in 1..65535, or a serial device ``/dev/...[,BAUD]``. Checked before anything is
    opened: pymavlink takes an unknown scheme for a serial port and fails much later.
    """
    if url.startswith("/dev/"):
        return url
    scheme, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    if scheme not in LINK_SCHEMES:
        raise ProtocolError(f"{url!r}: unknown MAVLink link scheme {scheme!r} (one of "
                            f"{', '.join(LINK_SCHEMES)}, or a /dev/ serial device)")
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ProtocolError(f"{url!r}: expected {scheme}:HOST:PORT with a port in 1-65535")
    return url
