"""``/cmd_vel`` as the UGV's velocity setpoint: checked, held briefly, never obeyed when bad.

A ROS 2 controller (Nav2's, teleop) commands a body twist: ``linear.x`` forward,
``linear.y`` left (m/s), ``angular.z`` yaw rate counter-clockwise (rad/s), REP 103. The
UGV's autopilot takes a NED velocity, so the twist is turned into the map frame at the
heading the yaw rate gives at the end of the frame:

    psi_1 = psi - w dt                (NED yaw turns clockwise; ROS's w counter-clockwise)
    vx = vf cos(psi_1) + vl sin(psi_1)
    vy = vf sin(psi_1) - vl cos(psi_1)

The body's heading follows its velocity (world_sim.ugv), so with psi_1 it turns at w (a
half-frame lead, psi - w dt / 2, would be the unicycle's chord but turn it at w / 2);
a pure rotation (vf = vl = 0) holds the heading, as the body cannot turn in place. A twist with a
non-finite component is rejected; the newest good one stays in force for ``hold``
seconds of simulation time, then the setpoint is a stop (a silent controller brakes the
robot, as Nav2's velocity smoother does on its timeout). Speeds above the UGV's limit are
clipped by the autopilot, as for MAVLink setpoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from protocol.messages import VehicleState, VelocityCommand

__all__ = ["CMD_VEL_HOLD", "CmdVel", "CmdVelGate", "map_velocity"]

CMD_VEL_HOLD = 0.5
"""Seconds of simulation time a /cmd_vel stays in force without a newer one."""


@dataclass(frozen=True, slots=True)
class CmdVel:
    """A body twist from /cmd_vel (m/s forward and left, rad/s counter-clockwise)."""

    forward: float
    left: float
    yaw_rate: float

    def problem(self) -> str | None:
        """Why the twist must not be obeyed, or None."""
        for name, value in (("linear.x", self.forward), ("linear.y", self.left),
                            ("angular.z", self.yaw_rate)):
            if not math.isfinite(value):
                return f"{name} = {value!r} is not finite"
        return None


def map_velocity(cmd: CmdVel, state: VehicleState, dt: float) -> tuple[float, float]:
    """The NED velocity (vx, vy) of ``cmd`` for a body at ``state`` over one frame of ``dt``."""
    psi = state.yaw - cmd.yaw_rate * dt
    c, s = math.cos(psi), math.sin(psi)
    return cmd.forward * c + cmd.left * s, cmd.forward * s - cmd.left * c


@dataclass(frozen=True, slots=True)
class CmdVelGate:
    """The twist in force and when (simulation time) it came; a step returns a new gate."""

    hold: float = CMD_VEL_HOLD
    latest: CmdVel | None = None
    since: float = -math.inf

    def offer(self, cmd: CmdVel, t: float) -> tuple[CmdVelGate, str | None]:
        """Take ``cmd`` (arrived at simulation time ``t``) unless it is bad: the new gate
        and None, or this gate and the reason it was rejected."""
        problem = cmd.problem()
        if problem is not None:
            return self, problem
        return replace(self, latest=cmd, since=t), None

    def setpoint(self, tick: int, t: float, state: VehicleState, dt: float
                 ) -> VelocityCommand:
        """The setpoint answering frame ``tick``: the twist in force, or a stop when none
        is or it is older than ``hold``."""
        if self.latest is None or t - self.since > self.hold:
            return VelocityCommand(tick, t, 0.0, 0.0)
        return VelocityCommand(tick, t, *map_velocity(self.latest, state, dt))
