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

A twist is in force from when it arrived (simulation time of the newest frame), or, for
a TwistStamped stamped in simulation time (``use_sim_time``), from its stamp: a stamp
ahead of the frame waits for it, so a script of stamped twists sent before the run
drives a lockstep run the same way every time, however the frames and DDS interleave.
A zero stamp (unset) or one more than ``SCHEDULE_LEAD`` ahead (a wall clock's) counts as
arrival; a stamp more than ``hold`` behind the frame is already stale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from protocol.messages import VehicleState, VelocityCommand

__all__ = ["CMD_VEL_HOLD", "SCHEDULE_LEAD", "SCHEDULE_MAX", "CmdVel", "CmdVelGate",
           "map_velocity", "ns_of"]

CMD_VEL_HOLD = 0.5
"""Seconds of simulation time a /cmd_vel stays in force without a newer one."""
SCHEDULE_LEAD = 3600.0
"""A stamp at most this far (s) ahead of the newest frame is simulation time."""
SCHEDULE_MAX = 256
"""Twists waiting for their stamp, at most: a flood of future stamps drops the farthest."""
NS = 1_000_000_000


def ns_of(t: float) -> int:
    """Simulation time (s) in integer ns, as stamps carry it (exact comparisons)."""
    return round(t * NS)


@dataclass(frozen=True, slots=True)
class CmdVel:
    """A body twist from /cmd_vel (m/s forward and left, rad/s counter-clockwise)."""

    forward: float
    left: float
    yaw_rate: float
    stamp_ns: int = 0
    """TwistStamped's header stamp (ns of simulation time); 0: unstamped."""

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


Entry = tuple[int, int, CmdVel]
"""(start ns, arrival order, twist): sorted, of two with one start the later wins."""


@dataclass(frozen=True, slots=True)
class CmdVelGate:
    """The twists and when (ns of simulation time) each is in force from; a step returns
    a new gate. Frames only move forward, so of the twists started by the newest frame
    only the latest is kept, with every twist still ahead (at most ``SCHEDULE_MAX``)."""

    hold: float = CMD_VEL_HOLD
    schedule: tuple[Entry, ...] = ()
    arrivals: int = 0
    used: int = -1
    """Arrival order of the twist that commanded the last frame (-1: none yet)."""
    superseded: int = 0
    """Twists dropped before they commanded a frame (replaced, or a flood's excess)."""

    def offer(self, cmd: CmdVel, t: float) -> tuple[CmdVelGate, str | None]:
        """Take ``cmd`` (arrived when the newest frame was at simulation time ``t``) unless
        it is bad: the new gate and None, or this gate and the reason it was rejected."""
        problem = cmd.problem()
        if problem is not None:
            return self, problem
        now = ns_of(t)
        start = cmd.stamp_ns if 0 < cmd.stamp_ns <= now + ns_of(SCHEDULE_LEAD) else now
        gate = replace(self, schedule=tuple(sorted((*self.schedule,
                                                     (start, self.arrivals, cmd)))),
                       arrivals=self.arrivals + 1)
        return gate.settled(now), None

    def in_force(self, t: float) -> Entry | None:
        """The twist in force at ``t`` (the latest started by then), None before any."""
        now = ns_of(t)
        started = [e for e in self.schedule if e[0] <= now]
        return started[-1] if started else None

    def pruned(self, t: float) -> CmdVelGate:
        """This gate once frame ``t`` has been answered: the twist that commanded it is
        used, and what no later frame can use is dropped."""
        force = self.in_force(t)
        gate = self.settled(ns_of(t))  # what the frames before used is not superseded
        if force is None or ns_of(t) - force[0] > ns_of(self.hold):
            return gate
        return replace(gate, used=force[1])

    def settled(self, now: int) -> CmdVelGate:
        """This gate at the newest frame ``now`` (ns): the latest started twist, the
        nearest ``SCHEDULE_MAX`` ahead; the rest counted as superseded."""
        started = [e for e in self.schedule if e[0] <= now]
        ahead = [e for e in self.schedule if e[0] > now]
        dropped = [e for e in started[:-1] if e[1] != self.used]
        room = SCHEDULE_MAX - len(started[-1:])
        dropped += ahead[room:]
        return replace(self, schedule=(*started[-1:], *ahead[:room]),
                       superseded=self.superseded + len(dropped))

    def setpoint(self, tick: int, t: float, state: VehicleState, dt: float
                 ) -> VelocityCommand:
        """The setpoint answering frame ``tick``: the twist in force, or a stop when none
        is or it started more than ``hold`` ago."""
        force = self.in_force(t)
        if force is None or ns_of(t) - force[0] > ns_of(self.hold):
            return VelocityCommand(tick, t, 0.0, 0.0)
        return VelocityCommand(tick, t, *map_velocity(force[2], state, dt))
