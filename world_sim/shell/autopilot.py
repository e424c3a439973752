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
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from protocol.errors import ProtocolError
from protocol.mavlink import (
    ARM_DISARM,
    SETPOINT_TYPES,
    UAV_SYSTEM,
    UGV_SYSTEM,
    MavlinkWriter,
    velocity_command_from,
)
from protocol.messages import VelocityCommand
from protocol.scenario import Scenario
from world_sim.shell.authority import Authority, Source

__all__ = ["MODES", "Autopilot", "Reply", "mode_of", "px4_custom_mode"]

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
LOG_EVERY = 100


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
                 counts: dict[str, int]) -> None:
        self.scenario, self.authority, self.log, self.counts = scenario, authority, log, counts
        self.armed = False
        self.mode = "GUIDED"
        self.params = {"SYSID_THISMAV": float(UGV_SYSTEM), "MAX_SPEED": scenario.ugv.max_speed,
                       "SP_TIMEOUT": scenario.ugv.setpoint_timeout}
        self.requested: list[tuple[int, int, float]] = []
        """(vehicle, message id, interval in s; 0 once, < 0 off) asked for, for the streams."""
        for key in ("setpoints", "ignored", "rejected_setpoints"):
            counts.setdefault(key, 0)

    @property
    def holding(self) -> bool:
        return self.mode == "HOLD"

    def handle(self, msg: Any, reply: Reply) -> VelocityCommand | None:
        """Answer ``msg``; the velocity setpoint it carries when the UGV obeys it."""
        kind = msg.get_type()
        target = int(getattr(msg, "target_system", 0))
        if target not in (0, UGV_SYSTEM, UAV_SYSTEM):
            return None
        vehicle = target or UGV_SYSTEM
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, vehicle, source, reply)
        elif kind == "SET_MODE":
            result = self._set_mode(vehicle, source, msg.base_mode, msg.custom_mode, 0, reply)
            reply(vehicle, lambda w: w.command_ack(11, result, *source))
        elif kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            self._params(msg, vehicle, reply)
        elif kind in SETPOINT_TYPES and vehicle == UGV_SYSTEM and self.authority.may_command(
                source, kind):
            return self._setpoint(msg, reply)
        return None

    def _command(self, msg: Any, vehicle: int, source: Source, reply: Reply) -> None:
        command = int(msg.command)
        p = (msg.param1, msg.param2, msg.param3, msg.param4)
        if command in ANSWERED:
            request = _request(command, p)
            result = MAV.MAV_RESULT_ACCEPTED if request[0] in REQUESTABLE else (
                MAV.MAV_RESULT_UNSUPPORTED)
            if result == MAV.MAV_RESULT_ACCEPTED:
                self.requested.append((vehicle, *request))
        elif vehicle == UAV_SYSTEM:
            result = MAV.MAV_RESULT_UNSUPPORTED  # the UAV flies the scenario
        elif command == ARM_DISARM:
            result = self._arm(source, p[0] >= 0.5)
        elif command == MAV.MAV_CMD_DO_SET_MODE:
            result = self._set_mode(vehicle, source, int(p[0]), int(p[1]), int(p[2]), reply)
        else:
            result = MAV.MAV_RESULT_UNSUPPORTED
        reply(vehicle, lambda w: w.command_ack(command, result, *source))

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
        if vehicle != UGV_SYSTEM or mode is None:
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
        params = self.params if vehicle == UGV_SYSTEM else {"SYSID_THISMAV": float(UAV_SYSTEM)}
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
            command = velocity_command_from(msg, self.scenario.map.dt)
        except ProtocolError as exc:
            self.counts["rejected_setpoints"] += 1
            if self.counts["rejected_setpoints"] % LOG_EVERY == 1:
                self.log.warning("rejected setpoint (%d so far): %s",
                                 self.counts["rejected_setpoints"], exc)
                text = "setpoint rejected: " + str(exc).removeprefix("mavlink: ")
                reply(UGV_SYSTEM, lambda w: w.statustext(text))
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


def _request(command: int, p: tuple[float, ...]) -> tuple[int, float]:
    """(message id, interval s) of REQUEST_MESSAGE (once: 0), SET_MESSAGE_INTERVAL (us)."""
    if command == MAV.MAV_CMD_SET_MESSAGE_INTERVAL:
        return int(p[0]), -1.0 if p[1] < 0 else p[1] / 1e6
    if command == MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        return int(MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION), 0.0
    return int(p[0]), 0.0
