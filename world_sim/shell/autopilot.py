"""What world_sim's vehicles answer to a companion computer or a ground station.

One handler for every MAVLink message that reaches world_sim, from Zenoh
(``ugv/mavlink/command``) or from a ``--mavlink-out`` link. The UGV (system 1) is
commandable; the UAV (system 2) flies the scenario and only answers. Every COMMAND_LONG
and COMMAND_INT gets a COMMAND_ACK (UNSUPPORTED for what is not handled), as MAVSDK and
QGroundControl time out otherwise.

Modes (``MODES``): GUIDED (alias OFFBOARD, the default) follows velocity setpoints; HOLD
brakes and ignores them. A mode arrives as SET_MODE or MAV_CMD_DO_SET_MODE, either in
PX4's custom-mode encoding (main mode 6 OFFBOARD, 4 AUTO -> HOLD) or ArduPilot Rover's
(15 GUIDED, 4 HOLD), or as the GUIDED flag of the base mode. The heartbeat reports PX4's
encoding (MAVSDK reads a generic autopilot that way). Arming, setpoints and modes obey
:class:`~world_sim.shell.authority.Authority`: the first to arm commands.

Every parameter a command uses is checked (finite, in range, whole where it is an id or
a mode) before it is used; a bad one is refused with MAV_RESULT_DENIED, counted
(``refused_commands``) and logged with a rate limit (:class:`Refusals`). A stream
request (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE) applies only to the link it came on, and
may not slow or stop what a planner or observer on that link needs (``NEEDED``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from protocol.errors import ProtocolError
from protocol.mavlink import (
    ARM_DISARM,
    SETPOINT_TYPES,
    UAV_SYSTEM,
    UGV_SYSTEM,
    MavlinkWriter,
    check_param,
    velocity_command_from,
)
from protocol.messages import VelocityCommand
from protocol.scenario import Scenario
from world_sim.shell.authority import Authority, Source
from world_sim.shell.refusals import Refusals

__all__ = ["MODES", "NEEDED", "Autopilot", "Reply", "StreamRequest", "mode_of",
           "px4_custom_mode"]

Reply = Callable[[int, Callable[[MavlinkWriter], bytes]], None]
"""reply(vehicle system id, build): send ``build(writer of that vehicle)`` back to the sender."""
MODES = {"GUIDED": (6, 0), "HOLD": (4, 3)}
"""Mode name -> PX4 (main mode, sub mode) reported in the heartbeat's custom_mode."""
_PX4_MAIN = {6: "GUIDED", 4: "HOLD"}
_ARDUROVER = {15: "GUIDED", 4: "HOLD"}
MAV = mavlink2
ANSWERED = frozenset((MAV.MAV_CMD_REQUEST_MESSAGE, MAV.MAV_CMD_SET_MESSAGE_INTERVAL,
                      MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES))
REQUESTABLE = frozenset((MAV.MAVLINK_MSG_ID_HEARTBEAT, MAV.MAVLINK_MSG_ID_SYS_STATUS,
                         MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED, MAV.MAVLINK_MSG_ID_ATTITUDE,
                         MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                         MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION, MAV.MAVLINK_MSG_ID_HOME_POSITION))
"""Messages REQUEST_MESSAGE / SET_MESSAGE_INTERVAL may name (the streams and two one-offs)."""
NEEDED = {MAV.MAVLINK_MSG_ID_HEARTBEAT: 1.0, MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.0,
          MAV.MAVLINK_MSG_ID_ATTITUDE: 0.0}
"""Stream -> longest period (s; 0: every frame) a ``--vehicle-link`` planner or observer
needs: the pose every frame, the heartbeat its failsafe watches."""
MESSAGE_ID_MAX = (1 << 24) - 1
"""MAVLink 2 message ids are 24 bits."""
INTERVAL_MAX_US = 3600e6
"""Longest stream period SET_MESSAGE_INTERVAL may ask for (us): an hour."""
MODE_MAX = float((1 << 32) - 1)
"""custom_mode is a uint32."""
SPEED_LIMIT = 2.0
"""Setpoints faster than this many times ``ugv.max_speed`` are refused, not clipped."""


@dataclass(frozen=True, slots=True)
class StreamRequest:
    """What a SET_MESSAGE_INTERVAL / REQUEST_MESSAGE asked of the link ``reply`` leads to."""

    reply: Reply
    vehicle: int
    message: int
    interval: float | None
    """Period (s) of the stream; -1: off; 0: its default; None: send it once now."""


def px4_custom_mode(mode: str) -> int:
    """The heartbeat's custom_mode of ``mode`` in PX4's encoding (main << 16 | sub << 24)."""
    main, sub = MODES[mode]
    return main << 16 | sub << 24


def mode_of(base_mode: int, custom_mode: int, sub_mode: int = 0) -> str | None:
    """The mode of a SET_MODE / DO_SET_MODE request, or None when it is not in the table."""
    if base_mode & MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        if custom_mode >= 1 << 16:  # PX4 packs main << 16 | sub << 24
            return _PX4_MAIN.get((custom_mode >> 16) & 0xFF)
        return _PX4_MAIN.get(custom_mode) if sub_mode else (
            _ARDUROVER.get(custom_mode) or _PX4_MAIN.get(custom_mode))
    return "GUIDED" if base_mode & MAV.MAV_MODE_FLAG_GUIDED_ENABLED else None


class Autopilot:
    """Armed state, mode and the answers of both vehicles; setpoints out of ``handle``.

    ``armed`` is what the last accepted ARM_DISARM said (the heartbeat reports it); the
    shell feeds it to :meth:`World.arm`, whose body ignores setpoints while disarmed.
    """

    def __init__(self, scenario: Scenario, authority: Authority, log: logging.Logger,
                 counts: dict[str, int], system: int = UGV_SYSTEM) -> None:
        self.scenario, self.authority, self.log, self.counts = scenario, authority, log, counts
        self.system = system
        """The UGV's MAVLink system id (a fleet's: protocol.fleet_processes.ugv_system)."""
        self.armed = False
        self.mode = "GUIDED"
        self.params = {"SYSID_THISMAV": float(system), "MAX_SPEED": scenario.ugv.max_speed,
                       "SP_TIMEOUT": scenario.ugv.setpoint_timeout}
        self.requested: list[StreamRequest] = []
        """Stream requests since the links last took them (:meth:`take_requests`)."""
        self.refusals = Refusals(log, counts)
        for key in ("setpoints", "ignored", "rejected_setpoints", "refused_commands"):
            counts.setdefault(key, 0)

    @property
    def holding(self) -> bool:
        return self.mode == "HOLD"

    def handle(self, msg: Any, reply: Reply) -> VelocityCommand | None:
        """Answer ``msg``; the velocity setpoint it carries when the UGV obeys it."""
        kind = msg.get_type()
        target = int(getattr(msg, "target_system", 0))
        if target not in (0, self.system, UAV_SYSTEM):
            return None
        vehicle = target or self.system
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, vehicle, source, reply)
        elif kind == "SET_MODE":
            result = self._set_mode(vehicle, source, msg.base_mode, msg.custom_mode, 0, reply)
            reply(vehicle, lambda w: w.command_ack(11, result, *source))
        elif kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            self._params(msg, vehicle, reply)
        elif kind in SETPOINT_TYPES and vehicle == self.system and self.authority.may_command(
                source, kind):
            return self._setpoint(msg, reply)
        return None

    def take_requests(self) -> list[StreamRequest]:
        """The stream requests since the last call (the links apply those of their own)."""
        requests, self.requested = self.requested, []
        return requests

    def _command(self, msg: Any, vehicle: int, source: Source, reply: Reply) -> None:
        command = int(msg.command)
        try:
            result = self._dispatch(msg, command, vehicle, source, reply)
        except ProtocolError as exc:
            result = int(MAV.MAV_RESULT_DENIED)
            self.refusals.refuse("refused_commands", f"system {source[0]} component "
                                 f"{source[1]}: {str(exc).removeprefix('mavlink: ')}")
        reply(vehicle, lambda w: w.command_ack(command, result, *source))

    def _dispatch(self, msg: Any, command: int, vehicle: int, source: Source,
                  reply: Reply) -> int:
        """The COMMAND_ACK result of ``command``; ProtocolError for a bad parameter."""
        if command in ANSWERED:
            return self._request(_request_of(msg, command, vehicle, reply))
        if vehicle == UAV_SYSTEM:
            return int(MAV.MAV_RESULT_UNSUPPORTED)  # the UAV flies the scenario
        if command == ARM_DISARM:
            return self._arm(source, check_param(msg, 1, 0, 1, what="1 arm, 0 disarm") == 1)
        if command == MAV.MAV_CMD_DO_SET_MODE:
            base = int(check_param(msg, 1, 0, 255, what="base mode"))
            custom = int(check_param(msg, 2, 0, MODE_MAX, what="custom mode"))
            sub = int(check_param(msg, 3, 0, MODE_MAX, what="custom sub mode"))
            return self._set_mode(vehicle, source, base, custom, sub, reply)
        return int(MAV.MAV_RESULT_UNSUPPORTED)

    def _request(self, request: StreamRequest) -> int:
        """Accept a stream request, unless it names no stream or would starve ``NEEDED``."""
        if request.message not in REQUESTABLE:
            return int(MAV.MAV_RESULT_UNSUPPORTED)
        interval, needed = request.interval, NEEDED.get(request.message)
        longest = None if needed is None else max(needed, self.scenario.map.dt)
        if interval is not None and longest is not None and (
                interval < 0.0 or interval > longest + 1e-9):
            asked = "off" if interval < 0.0 else f"{interval:g} s"
            raise ProtocolError(f"mavlink: SET_MESSAGE_INTERVAL {request.message}: {asked} "
                                f"would starve a stream a planner needs (at most {longest:g} s)")
        self.requested.append(request)
        return int(MAV.MAV_RESULT_ACCEPTED)

    def _arm(self, source: Source, arm: bool) -> int:
        if not self.authority.may_arm(source, arm):
            return int(MAV.MAV_RESULT_DENIED)
        if arm != self.armed:
            self.log.info("%s", "armed" if arm else "disarmed")
        self.armed = arm
        return int(MAV.MAV_RESULT_ACCEPTED)

    def _set_mode(self, vehicle: int, source: Source, base: int, custom: int, sub: int,
                  reply: Reply) -> int:
        mode = mode_of(base, custom, sub)
        if vehicle != self.system or mode is None:
            text = f"mode {base}/{custom}/{sub} not supported: GUIDED, OFFBOARD, HOLD"
            self.log.warning("system %d component %d asked for %s", *source, text)
            reply(vehicle, lambda w: w.statustext(text))
            return int(MAV.MAV_RESULT_UNSUPPORTED)
        if self.authority.commander not in (None, source) and source != self.authority.gcs:
            self.authority.may_command(source, "SET_MODE")  # counted and logged as forged
            return int(MAV.MAV_RESULT_DENIED)
        if mode != self.mode:
            self.log.info("mode %s (from system %d component %d)", mode, *source)
        self.mode = mode
        return int(MAV.MAV_RESULT_ACCEPTED)

    def _params(self, msg: Any, vehicle: int, reply: Reply) -> None:
        """Answer with the few read-only parameters (PARAM_SET gets the value it cannot change)."""
        params = self.params if vehicle == self.system else {"SYSID_THISMAV": float(UAV_SYSTEM)}
        names = list(params)
        if msg.get_type() == "PARAM_REQUEST_LIST":
            wanted = names
        else:
            name = msg.param_id if isinstance(msg.param_id, str) else ""
            index = int(getattr(msg, "param_index", -1))
            wanted = [name] if name in params else names[index:index + 1] if index >= 0 else []
        for name in wanted:
            reply(vehicle, _param_value(name, params[name], len(names), names.index(name)))

    def _setpoint(self, msg: Any, reply: Reply) -> VelocityCommand | None:
        try:
            command = velocity_command_from(msg, self.scenario.map.dt,
                                            SPEED_LIMIT * self.scenario.ugv.max_speed)
        except ProtocolError as exc:
            text = "setpoint rejected: " + str(exc).removeprefix("mavlink: ")
            if self.refusals.refuse("rejected_setpoints", str(exc), "rejected setpoint"):
                reply(self.system, lambda w: w.statustext(text))
            return None
        if self.holding:
            self.counts["ignored"] += 1
            return None
        if not self.armed:  # passed on: the body's arming gate ignores it (world_sim.ugv)
            self.counts["ignored"] += 1
        else:
            self.counts["setpoints"] += 1
        return command


def _param_value(name: str, value: float, count: int, index: int
                 ) -> Callable[[MavlinkWriter], bytes]:
    return lambda w: w.param_value(name, value, count, index)


def _request_of(msg: Any, command: int, vehicle: int, reply: Reply) -> StreamRequest:
    """The request of SET_MESSAGE_INTERVAL (param2 in us: -1 off, 0 default),
    REQUEST_MESSAGE (once) or REQUEST_AUTOPILOT_CAPABILITIES; ProtocolError on a bad param."""
    if command == MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        return StreamRequest(reply, vehicle, int(MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION), None)
    message = int(check_param(msg, 1, 0, MESSAGE_ID_MAX, what="a message id"))
    if command == MAV.MAV_CMD_REQUEST_MESSAGE:
        return StreamRequest(reply, vehicle, message, None)
    interval = check_param(msg, 2, -1.0, INTERVAL_MAX_US, integral=False,
                           what="us; -1 off, 0 default")
    if -1.0 < interval < 0.0:
        raise ProtocolError(f"mavlink: SET_MESSAGE_INTERVAL param2: {interval!r} us is "
                            f"neither -1 (off), 0 (default) nor a period")
    return StreamRequest(reply, vehicle, message, -1.0 if interval < 0 else interval / 1e6)
