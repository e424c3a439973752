"""world-sim process: serves the scenario, publishes truth and MAVLink telemetry, obeys setpoints.

It plays the UGV's autopilot (guided/offboard mode) and the UAV. In ``lockstep`` mode it
publishes frame k and advances only when the setpoint for frame k arrives, or after
``timing.lockstep_timeout`` (counted); while no planner is alive it paces at wall time.
In ``realtime`` mode it steps every ``dt / speed_factor`` wall seconds with whatever
setpoint arrived last. Exit status: 0 success, 3 collision, 4 timeout, 2 bad input,
5 peers never came, 130 stopped by a signal.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections.abc import Callable, Sequence

import msgpack
import zenoh

from protocol.errors import ExitCode, ProtocolError
from protocol.identity import Identity, IdentityWatch, scenario_digest
from protocol.keys import RunKeys
from protocol.mavlink import PAYLOAD_MAX, UGV_SYSTEM, MavlinkParser, MavlinkWriter, check_link_url
from protocol.messages import VelocityCommand, WorldTruth
from protocol.scenario import Scenario, to_dict
from protocol.session import Inbox, LivelinessWatch
from protocol.shell import (
    Process,
    add_common_arguments,
    peak_rss_mib,
    run_process,
    setup_logging,
)
from world_sim.shell.authority import Authority, parse_source
from world_sim.shell.autopilot import Autopilot
from world_sim.shell.latency import LatencyLog
from world_sim.shell.mavlink_out import DEFAULT_HOME, MavlinkOut, parse_home
from world_sim.shell.telemetry import Telemetry
from world_sim.world import World

__all__ = ["main"]

COMMAND_INBOX = 1024
"""Command payloads waiting at most (a flood drops the oldest, counted)."""


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="world-sim", description=__doc__.splitlines()[0])
    add_common_arguments(p, listens=True)
    p.add_argument("--wait-for", default="uav_observer,ugv_planner",
                   help="comma-separated processes whose liveliness tokens must be alive "
                        "before frame 0 (default: %(default)s; empty: start at once)")
    p.add_argument("--start-timeout", type=float, default=60.0,
                   help="give up when they are not alive after this many s (default: 60)")
    p.add_argument("--gcs", type=_source, metavar="SYSTEM/COMPONENT",
                   help="MAVLink ids of a ground station that may always arm and disarm "
                        "(default: none; commands are taken only from whoever armed)")
    p.add_argument("--mavlink-out", action="append", default=[], metavar="URL",
                   help="also expose the UGV (system 1) and the UAV (system 2) as MAVLink "
                        "vehicles on this link, repeatable (udpout:127.0.0.1:14550, "
                        "udpin:0.0.0.0:14540, tcpin:127.0.0.1:5760)")
    p.add_argument("--home", type=_home, default=DEFAULT_HOME, metavar="LAT,LON,ALT",
                   help="geodetic origin of the map for GLOBAL_POSITION_INT on "
                        "--mavlink-out (default: %(default)s)")
    return p.parse_args(argv)


def _home(text: str) -> object:
    try:
        return parse_home(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _source(text: str) -> tuple[int, int]:
    try:
        return parse_source(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.scenario is None:
        setup_logging("world_sim", args.log_level).error(
            "--scenario is required: world_sim is the scenario's source of truth")
        return ExitCode.BAD_INPUT
    for url in args.mavlink_out:
        try:
            check_link_url(url)
        except ProtocolError as exc:
            setup_logging("world_sim", args.log_level).error("--mavlink-out %s", exc)
            return ExitCode.BAD_INPUT

    def body(ctx: Process) -> int:
        waits = [ctx.keys.alive(n) for n in args.wait_for.split(",") if n]
        shell = WorldShell(ctx.session, ctx.scenario, ctx.keys, ctx.stop, ctx.log, args.gcs)
        shell.links = MavlinkOut(args.mavlink_out, args.home, ctx.scenario.map.dt, ctx.log)
        try:
            return shell.run(waits, args.start_timeout)
        finally:
            shell.links.close()

    return run_process("world_sim", args, body)


class WorldShell:
    """Wires a :class:`World` to Zenoh: one loop, no work in callbacks."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger,
                 gcs: tuple[int, int] | None = None) -> None:
        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.world = World(scenario, armed=False)  # until an ARM_DISARM is accepted
        self.inbox = Inbox(COMMAND_INBOX, PAYLOAD_MAX)
        self.authority = Authority(log, gcs)
        self.parser = MavlinkParser()
        self.telemetry = Telemetry(session, keys, scenario)
        self.latest: VelocityCommand | None = None
        self.counts = {"lockstep_timeouts": 0, "dropped": 0, "setpoints": 0, "ignored": 0,
                       "stalls": 0}
        self.autopilot = Autopilot(scenario, self.authority, log, self.counts)
        self.links = MavlinkOut([], DEFAULT_HOME, scenario.map.dt, log)
        self.latency = LatencyLog()
        self.warned: set[Identity] = set()

    def run(self, waits: list[str], start_timeout: float) -> int:
        self.me = Identity(time.time_ns(), str(self.session.zid()),
                           scenario_digest(self.scenario))
        self.identities = IdentityWatch(self.session, self.keys)
        identity = self.session.liveliness().declare_token(self.me.key(self.keys))
        try:
            return self._serve(waits, start_timeout)
        finally:
            identity.undeclare()  # type: ignore[no-untyped-call]
            self.identities.undeclare()

    def _impostor(self) -> bool:
        """True when an older world_sim serves this run (this one must go); a newer one
        is logged once."""
        for other in self.identities.others(self.me):
            if other < self.me:
                self.log.error("another world_sim (zid %s, scenario %s) already serves run %s: "
                               "exiting", other.zid, other.digest, self.keys.run)
                return True
        for other in self.identities.seen(self.me):
            if other > self.me and other not in self.warned:
                self.warned.add(other)
                self.log.warning("a second world_sim (zid %s, scenario %s) joined run %s; it "
                                 "should exit", other.zid, other.digest, self.keys.run)
        return False

    def _serve(self, waits: list[str], start_timeout: float) -> int:
        scenario_bytes = msgpack.packb(to_dict(self.scenario), use_bin_type=True)
        with (self.session.declare_queryable(
                  self.keys.world_scenario,
                  lambda q: q.reply(self.keys.world_scenario, scenario_bytes)),
              self.session.declare_subscriber(self.keys.ugv_command, self.inbox.callback)):
            token = self.session.liveliness().declare_token(self.keys.alive("world_sim"))
            watch = LivelinessWatch(self.session, self.keys.alive_all)
            try:
                return self._episode(watch, waits, start_timeout)
            finally:
                self.log.info("counts %s", {**self.counts, "forged": self.authority.forged,
                                            **self.inbox.dropped,
                                            "peak_rss_mib": peak_rss_mib()})
                self.log.info("%s", self.latency.summary())
                watch.undeclare()
                token.undeclare()  # type: ignore[no-untyped-call]

    def _episode(self, watch: LivelinessWatch, waits: list[str], start_timeout: float) -> int:
        self.log.info("run %s: waiting for %s", self.keys.run, waits or "nobody")
        deadline = time.monotonic() + start_timeout
        while not self._impostor():
            if watch.wait_for(waits, 0.05):
                break
            self._handle_commands(0.0)  # ACK arming while the others come up
            self.links.idle(self.world.truth, self.autopilot)
            if self.stop.is_set():
                return ExitCode.STOPPED
            if time.monotonic() > deadline:
                missing = sorted(set(waits) - watch.alive())
                self.log.error("not alive after %.0f s: %s", start_timeout, missing)
                return ExitCode.PEER_UNAVAILABLE
        else:
            return ExitCode.BAD_INPUT
        self.log.info("starting %s (%s, seed %d)", self.scenario.name,
                      self.scenario.timing.mode, self.scenario.seed)
        planner_key = self.keys.alive("ugv_planner")
        truth = self.world.truth
        period = self.scenario.map.dt / self.scenario.timing.speed_factor
        next_frame = time.monotonic()
        while not self.world.done and not self.stop.is_set():
            if self._impostor():
                return ExitCode.BAD_INPUT
            self.telemetry.publish(truth, self.latest, self.autopilot.armed)
            self.links.publish(truth, self.autopilot)
            self.latency.published(truth.tick)
            next_frame += period
            if self.scenario.timing.mode == "lockstep" and watch.is_alive(planner_key):
                command = self._await_setpoint(truth.tick, watch, planner_key)
                # the planner paces lockstep; should it go, pace at wall time from now on
                next_frame = time.monotonic()
            else:
                command = self._await_deadline(next_frame)
                next_frame, command = self._no_catch_up(next_frame, period, truth, command)
            if self.autopilot.holding:
                command = VelocityCommand(truth.tick, truth.t, 0.0, 0.0)
            self.world.arm(self.autopilot.armed)
            truth, events = self.world.step(command, time.time_ns())
            for event in events:
                self.telemetry.publish_event(event)
                self.log.info("event %s tick %d obstacle %d waypoint %d", event.kind,
                              event.tick, event.obstacle_id, event.waypoint_index)
        if self.stop.is_set():
            return ExitCode.STOPPED
        self.telemetry.publish(truth, self.latest, self.autopilot.armed)
        self.links.publish(truth, self.autopilot)
        self.stop.wait(0.2)  # let the last frame and events leave before the session closes
        self.log.info("outcome %s at t=%.1f s", self.world.outcome, truth.t)
        return ExitCode.of_outcome(str(self.world.outcome))

    def _await_setpoint(self, tick: int, watch: LivelinessWatch, planner_key: str
                        ) -> VelocityCommand | None:
        """Lockstep: the setpoint for ``tick``, or None after the timeout / planner loss."""
        deadline = time.monotonic() + self.scenario.timing.lockstep_timeout
        while time.monotonic() < deadline and not self.stop.is_set():
            for command in self._handle_commands(0.02):
                if command.tick == tick:
                    return command
            if not watch.is_alive(planner_key):
                return None
        self.counts["lockstep_timeouts"] += 1
        self.log.warning("no setpoint for tick %d within %.1f s", tick,
                         self.scenario.timing.lockstep_timeout)
        return None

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

    def _await_deadline(self, deadline: float) -> VelocityCommand | None:
        """Realtime: sleep until the frame is due; the newest setpoint that arrived meanwhile."""
        newest = None
        while (remaining := deadline - time.monotonic()) > 0 and not self.stop.is_set():
            for command in self._handle_commands(remaining):
                newest = command
        for command in self._handle_commands(0.0):
            newest = command
        return newest

    def _handle_commands(self, timeout: float) -> list[VelocityCommand]:
        """Parse waiting command payloads and link messages; return accepted setpoints."""
        if self.links:  # poll the links at least every 20 ms
            timeout = min(timeout, 0.02)
        first = self.inbox.get(timeout) if timeout > 0 else None
        items = ([first] if first else []) + self.inbox.drain()
        setpoints = []
        for item in items:
            try:
                messages = self.parser.parse(item.payload)
            except ProtocolError as exc:
                self.counts["dropped"] += 1
                self.log.warning("dropped command payload: %s", exc)
                continue
            for msg in messages:
                setpoints.append(self.autopilot.handle(msg, self._zenoh_reply))
        setpoints += [self.autopilot.handle(msg, reply) for msg, reply in self.links.receive()]
        for command in (c for c in setpoints if c is not None):
            self.latest = command
            self.latency.answered(command.tick)
        return [c for c in setpoints if c is not None]

    def _zenoh_reply(self, system: int, build: Callable[[MavlinkWriter], bytes]) -> None:
        """Replies to Zenoh commands go on the UGV's telemetry key (only it is addressed)."""
        if system == UGV_SYSTEM:
            self.telemetry.reply(build)


if __name__ == "__main__":
    raise SystemExit(main())
