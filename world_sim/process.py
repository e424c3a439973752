"""world-sim process: serves the scenario, publishes truth and MAVLink telemetry, obeys setpoints.

It plays the UGV's autopilot (guided/offboard mode) and the UAV. In ``lockstep`` mode it
publishes frame k and advances only when the setpoint for frame k arrives, however long
that takes in wall time once the planner has been seen (a stalled process changes nothing
in simulation time): it logs every ``timing.lockstep_timeout``, publishes frame k again
every :data:`RESEND` s (links that dropped meanwhile lost it; receivers ignore a frame
they had) and ends the run with exit 5 after ``--give-up`` s of waiting, its own stalls
not counted. Until a planner is seen it paces at wall time. The planner is the
``--commander``: ugv_planner, or the ROS 2 bridge when it commands.
In ``realtime`` mode it steps every ``dt / speed_factor`` wall seconds with whatever
setpoint arrived last. Exit status: 0 success, 3 collision, 4 timeout, 2 bad input,
5 peers never came, 130 stopped by a signal.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import logging
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack

import msgpack
import zenoh

from protocol.codec import encode
from protocol.errors import ExitCode
from protocol.fleet import is_fleet
from protocol.keys import RunKeys
from protocol.links import CommandLink
from protocol.messages import VelocityCommand, WorldTruth
from protocol.scenario import Scenario, to_dict
from protocol.shell.identity import Identity, IdentityWatch, impostor, scenario_digest
from protocol.shell.process import (
    Process,
    add_common_arguments,
    argument_type,
    bad_link_url,
    peak_rss_mib,
    run_process,
    setup_logging,
)
from protocol.shell.session import LivelinessWatch
from protocol.shell.signing_key import read_key
from protocol.shell.trace import TRACE, frame, mark
from protocol.signing import Signing
from world_sim.shell.authority import Authority, parse_source
from world_sim.shell.autopilot import Autopilot
from world_sim.shell.intake import LINK_POLL, CommandIntake
from world_sim.shell.mavlink_out import DEFAULT_HOME, MavlinkOut, parse_home
from world_sim.shell.telemetry import Telemetry
from world_sim.world import World

__all__ = ["RESEND", "main"]

RESEND = 0.5
"""Lockstep: wall seconds between publications of a frame whose setpoint has not come.
Shorter than the 1 s link lease, so a link that came back gets the frame soon."""
OWN_STALL = 0.25
"""A gap this long (s) between two polls of the wait is world_sim's own stall (SIGSTOP, a
starved CPU): it counts neither as waiting for the planner nor towards ``--give-up``."""


class GaveUp(Exception):
    """Lockstep waited ``--give-up`` s for a setpoint: the planner has gone for good."""


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="world-sim", description=__doc__.splitlines()[0])
    add_common_arguments(p, listens=True)
    p.add_argument("--wait-for", default="uav_observer,ugv_planner",
                   help="comma-separated processes whose liveliness tokens must be alive "
                        "before frame 0 (default: %(default)s; empty: start at once)")
    p.add_argument("--start-timeout", type=float, default=60.0,
                   help="give up when they are not alive after this many s (default: 60)")
    p.add_argument("--gcs", type=argument_type(parse_source), metavar="SYSTEM/COMPONENT",
                   help="MAVLink ids of a ground station that may always arm and disarm "
                        "(default: none; commands are taken only from whoever armed)")
    p.add_argument("--mavlink-out", action="append", default=[], metavar="URL",
                   help="also expose the UGV (system 1) and the UAV (system 2) as MAVLink "
                        "vehicles on this link, repeatable (udpout:127.0.0.1:14550, "
                        "udpin:0.0.0.0:14540, tcpin:127.0.0.1:5760)")
    p.add_argument("--home", type=argument_type(parse_home), default=DEFAULT_HOME,
                   metavar="LAT,LON,ALT",
                   help="geodetic origin of the map for GLOBAL_POSITION_INT on "
                        "--mavlink-out (default: %(default)s)")
    p.add_argument("--give-up", type=argument_type(_positive), default=60.0,
                   metavar="SECONDS",
                   help="lockstep: end the run (exit 5) after waiting this long for one "
                        "frame's setpoint, world_sim's own stalls not counted "
                        "(default: %(default)s)")
    p.add_argument("--mavlink-key", type=argument_type(read_key), metavar="FILE",
                   help="MAVLink 2 signing key (32 bytes, or 64 hex digits; mode 0600): obey "
                        "only frames signed with it, on Zenoh and on --mavlink-out, and sign "
                        "what the links send (default: no signing)")
    return p.parse_args(argv)


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0.0 or value == float("inf"):
        raise ValueError(f"{text!r} is not a positive finite number of seconds")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.scenario is None:
        setup_logging("world_sim", args.log_level).error(
            "--scenario is required: world_sim is the scenario's source of truth")
        return ExitCode.BAD_INPUT
    if bad_link_url("world_sim", args.log_level, "--mavlink-out", args.mavlink_out):
        return ExitCode.BAD_INPUT

    def body(ctx: Process) -> int:
        if is_fleet(ctx.scenario):  # every vehicle on its own keys (world_sim.shell.fleet_node)
            from world_sim.shell.fleet_node import run_fleet

            return run_fleet(ctx, args)
        waits = [ctx.keys.alive(n) for n in args.wait_for.split(",") if n]
        signing = None if args.mavlink_key is None else Signing(args.mavlink_key)
        links = MavlinkOut(args.mavlink_out, args.home, ctx.scenario.map.dt, ctx.log, signing)
        try:
            shell = WorldShell(ctx.session, ctx.scenario, ctx.keys, ctx.stop, ctx.log,
                               args.gcs, links)
            shell.give_up = args.give_up
            shell.commander = args.commander
            if args.mavlink_key is not None:
                shell.intake.require_signing(args.mavlink_key)
                ctx.log.info("MAVLink signing required of every command")
            return shell.run(waits, args.start_timeout)
        finally:
            links.close()

    return run_process("world_sim", args, body)


class WorldShell:
    """Wires a :class:`World` to Zenoh: one loop, no work in callbacks."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger,
                 gcs: tuple[int, int] | None = None, links: MavlinkOut | None = None) -> None:
        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.world = World(scenario, armed=False)  # until an ARM_DISARM is accepted
        self.authority = Authority(log, gcs)
        # lockstep: the threads the frame's pose and telemetry woke (the observer's pose
        # callback, the planner's telemetry callback) run before the truth goes out, not
        # inside the frame's round trip, when the stack shares one CPU (cosim up's
        # placement); with a CPU to spare the yield returns at once
        self.telemetry = Telemetry(session, keys, scenario,
                                   yield_before_truth=scenario.timing.mode == "lockstep")
        self.counts = {"lockstep_timeouts": 0, "dropped": 0, "setpoints": 0, "ignored": 0,
                       "stalls": 0, "resent_frames": 0}
        self.give_up = 60.0
        """Lockstep: seconds one frame's setpoint is waited for before the run ends."""
        self.commander = "ugv_planner"
        """Whose liveliness token and setpoints pace lockstep (``--commander``)."""
        self.trajectory = hashlib.sha256()
        """Every frame's truth without its wall stamp: equal digests, equal runs."""
        self.autopilot = Autopilot(scenario, self.authority, log, self.counts)
        self.links = links if links is not None else MavlinkOut([], DEFAULT_HOME,
                                                                scenario.map.dt, log)
        self.intake = CommandIntake(self.autopilot, self.links, self.telemetry, self.counts,
                                    log)
        self.warned: set[Identity] = set()
        # lockstep: links.command where the setpoint is consumed (realtime: the planner's
        # sending side), the same model and stream as in-process (protocol/links.py)
        self.command_link = (CommandLink(scenario) if scenario.timing.mode == "lockstep"
                             else None)

    def run(self, waits: list[str], start_timeout: float) -> int:
        self.me = Identity(time.time_ns(), str(self.session.zid()),
                           scenario_digest(self.scenario))
        scenario_bytes = msgpack.packb(to_dict(self.scenario), use_bin_type=True)
        with ExitStack() as stack:
            self.identities = stack.enter_context(IdentityWatch(self.session, self.keys))
            stack.enter_context(self.session.liveliness().declare_token(self.me.key(self.keys)))
            stack.enter_context(self.session.declare_queryable(
                self.keys.world_scenario,
                lambda q: q.reply(self.keys.world_scenario, scenario_bytes)))
            terrain_bytes = encode(self.world.terrain_map)  # "true map" mode
            stack.enter_context(self.session.declare_queryable(
                self.keys.world_terrain,
                lambda q: q.reply(self.keys.world_terrain, terrain_bytes)))
            stack.enter_context(self.session.declare_subscriber(self.keys.ugv_command,
                                                                self.intake.inbox.callback))
            stack.enter_context(self.session.liveliness().declare_token(
                self.keys.alive("world_sim")))
            watch = stack.enter_context(LivelinessWatch(self.session, self.keys.alive_all))
            stack.callback(self._log_counts)
            stack.callback(self.telemetry.close)
            refused = self._start(watch, waits, start_timeout)
            if refused is not None:
                return refused
            try:
                return self._episode(watch)
            except GaveUp:
                return ExitCode.PEER_UNAVAILABLE

    def _log_counts(self) -> None:
        self.log.info("counts %s", {**self.counts, "forged": self.authority.forged,
                                    **self.intake.inbox.dropped, **self._link_counts(),
                                    "peak_rss_mib": peak_rss_mib()})
        self.log.info("%s", self.intake.latency.summary())

    def _link_counts(self) -> dict[str, int]:
        """``links_<name>_*``: lockstep's command feed, realtime's sending sides."""
        feed = self.command_link.feed if self.command_link is not None else None
        counts = {} if feed is None else {f"links_command_{k}": v
                                          for k, v in feed.summary().items()}
        return {**counts, **self.telemetry.link_counts()}

    def _impostor(self) -> bool:
        return impostor(self.identities, self.me, self.warned, self.log)

    def _start(self, watch: LivelinessWatch, waits: list[str], start_timeout: float
               ) -> ExitCode | None:
        """Wait for ``waits`` to be alive, answering arming meanwhile; the exit status on
        an impostor, a stop or the start timeout, else None."""
        self.log.info("run %s: waiting for %s", self.keys.run, waits or "nobody")
        deadline = time.monotonic() + start_timeout
        while not self._impostor():
            if watch.wait_for(waits, 0.05):
                return None
            self.intake.poll(0.0)  # ACK arming while the others come up
            self.links.idle(self.world.truth, self.autopilot)
            if self.stop.is_set():
                return ExitCode.STOPPED
            if time.monotonic() > deadline:
                missing = sorted(set(waits) - watch.alive())
                self.log.error("not alive after %.0f s: %s", start_timeout, missing)
                return ExitCode.PEER_UNAVAILABLE
        return ExitCode.BAD_INPUT

    def _episode(self, watch: LivelinessWatch) -> int:
        self.log.info("starting %s (%s, seed %d)", self.scenario.name,
                      self.scenario.timing.mode, self.scenario.seed)
        timing = self.scenario.timing
        planner_key = self.keys.alive(self.commander)
        truth = self.world.truth
        period = self.scenario.map.dt / timing.speed_factor
        next_frame = time.monotonic()
        planner_seen = False
        while not self.world.done and not self.stop.is_set():
            if self._impostor():
                return ExitCode.BAD_INPUT
            if TRACE:
                mark("publish", truth.tick)
            self._publish(truth)
            self.intake.latency.published(truth.tick)
            if TRACE:
                mark("published", truth.tick)
            next_frame += period
            planner_seen = planner_seen or watch.is_alive(planner_key)
            if timing.mode == "lockstep" and planner_seen:
                command = self._await_setpoint(truth, lambda: watch.is_alive(planner_key))
                if TRACE:  # the setpoint's arrival ("in command") belongs to this frame
                    mark("got", truth.tick)
                    frame(truth.tick)
                # the planner paces lockstep; should it go, pace at wall time from now on
                next_frame = time.monotonic()
            else:
                command = self.intake.await_deadline(next_frame, self.stop)
                next_frame, command = self._no_catch_up(next_frame, period, truth, command)
            if self.command_link is not None:
                command = self._over_command_link(self.command_link, command, truth.t)
            if self.autopilot.holding:
                command = VelocityCommand(truth.tick, truth.t, 0.0, 0.0)
            self.world.arm(self.autopilot.armed)
            truth, events = self.world.step(command, time.time_ns())
            if TRACE:
                mark("stepped", truth.tick - 1)
            for event in events:
                self.telemetry.publish_event(event)
                self.log.info("event %s tick %d obstacle %d waypoint %d", event.kind,
                              event.tick, event.obstacle_id, event.waypoint_index)
        if self.stop.is_set():
            return ExitCode.STOPPED
        self._publish(truth)
        self.stop.wait(0.2)  # let the last frame and events leave before the session closes
        self.log.info("outcome %s at t=%.1f s", self.world.outcome, truth.t)
        self.log.info("trajectory digest %s", self.trajectory.hexdigest())
        return ExitCode.of_outcome(str(self.world.outcome))

    def _publish(self, truth: WorldTruth) -> None:
        self.trajectory.update(encode(dataclasses.replace(truth, stamp_ns=0)))
        self.telemetry.publish(truth, self.intake.latest, self.autopilot.armed)
        self.links.publish(truth, self.autopilot)

    def _await_setpoint(self, truth: WorldTruth, planner_alive: Callable[[], bool]
                        ) -> VelocityCommand | None:
        """Lockstep: frame ``truth.tick``'s setpoint, waited for as long as it takes (None
        only on a stop); raises :class:`GaveUp` after ``give_up`` s of waiting.

        No wall-clock bound may step the world without it: that would make a stalled
        process change the trajectory. Every RESEND s the frame goes out again (truth and
        telemetry, not the --mavlink-out links): a link that dropped while a process was
        stopped lost it, and each receiver ignores a frame it already had."""
        waited, last, logged, resend = 0.0, time.monotonic(), 0.0, RESEND
        while not self.stop.is_set():
            for command in self.intake.poll(LINK_POLL):
                if command.tick == truth.tick:
                    return command
            now = time.monotonic()
            waited += min(now - last, OWN_STALL)  # world_sim's own stall is not waiting
            last = now
            if waited >= resend:
                resend = waited + RESEND
                self.counts["resent_frames"] += 1
                self.telemetry.publish(truth, self.intake.latest, self.autopilot.armed)
            if waited - logged >= self.scenario.timing.lockstep_timeout:
                logged = waited
                self._log_wait(truth.tick, waited, planner_alive())
        return None

    def _log_wait(self, tick: int, waited: float, alive: bool) -> None:
        """Once per ``timing.lockstep_timeout`` of waiting; the end after ``give_up``."""
        self.counts["lockstep_timeouts"] += 1
        if waited >= self.give_up:
            self.log.error("no setpoint for tick %d after %.0f s (--give-up): the planner is "
                           "gone, ending the run", tick, waited)
            raise GaveUp
        self.log.warning("no setpoint for tick %d after %.1f s (planner %s): waiting; lockstep "
                         "does not step without it", tick, waited,
                         "alive" if alive else "not seen now")

    def _over_command_link(self, link: CommandLink, command: VelocityCommand | None, t: float
                           ) -> VelocityCommand | None:
        """Lockstep: the setpoint that crossed ``links.command`` this frame, None when no
        newer one did; the telemetry's echo is then the setpoint in force."""
        command = link.deliver(command, t if command is None else command.t)
        self.intake.latest = None if link.feed.newest is None else link.feed.newest[1]
        return command

    def _no_catch_up(self, next_frame: float, period: float, truth: WorldTruth,
                     command: VelocityCommand | None
                     ) -> tuple[float, VelocityCommand | None]:
        """After a stall (SIGSTOP, a loaded host) go on from now, not with a burst of
        frames faster than the planner can answer; a stall longer than the setpoint
        timeout (in wall time, as on a real autopilot) also expires the setpoint: brake."""
        late = time.monotonic() - next_frame
        if late <= period:
            return next_frame, command
        self.counts["stalls"] += 1
        self.log.warning("realtime frame %.1f s late: continuing from now", late)
        if late * self.scenario.timing.speed_factor > self.scenario.ugv.setpoint_timeout:
            self.log.warning("setpoint older than ugv.setpoint_timeout after the stall: braking")
            command = VelocityCommand(truth.tick, truth.t, 0.0, 0.0)
        return time.monotonic(), command


if __name__ == "__main__":
    raise SystemExit(main())
