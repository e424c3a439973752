"""ugv-planner process: the companion computer. Tracks + own telemetry in, MAVLink setpoints out.

It arms the UGV (COMMAND_LONG, waits for the COMMAND_ACK) before it declares itself
alive, then streams one SET_POSITION_TARGET_LOCAL_NED per frame. In ``lockstep`` mode it
answers frame k (its telemetry) with the plan for frame k's tracks; in ``realtime`` mode
it plans as soon as newer tracks arrive, and at least once per frame. Failsafe: it
commands a stop while the observer's liveliness token is gone, and in realtime also
while its tracks or telemetry are older than ``timing.tracks_stale`` /
``telemetry_stale`` (lockstep waits for frame k's tracks instead, see
LOCKSTEP_TRACK_WAIT), and resumes when they return. It never subscribes to
``world/truth``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import threading
import time
from collections.abc import Sequence

import zenoh

from protocol.codec import encode
from protocol.errors import ExitCode, ProtocolError, ScenarioError
from protocol.keys import RunKeys
from protocol.links import PlannerLinks
from protocol.mavlink import check_link_url
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.scenario import Scenario
from protocol.session import LivelinessWatch
from protocol.shell import (
    Process,
    add_common_arguments,
    peak_rss_mib,
    run_process,
    setup_logging,
)
from ugv_planner.registry import make_planner
from ugv_planner.shell.link import UgvLink
from ugv_planner.shell.vehicle_link import VehicleLink

__all__ = ["main"]

OBSERVER_WAIT = 5.0
"""Seconds the planner waits, once armed, to see the observer before it goes live."""
OBSERVER_GRACE = 1.0
"""Seconds after the first frame within which a never-seen observer is waited for."""
LOCKSTEP_TRACK_WAIT = 0.75
"""Lockstep waits for frame k's tracks while the observer is alive, up to this fraction of
``timing.lockstep_timeout`` (wall time), so a slow observer under load costs time, not
determinism; world_sim waits the whole timeout, so the planner always answers first.
A frozen observer loses its token at the 1 s link lease and is caught sooner."""


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="ugv-planner", description=__doc__.splitlines()[0])
    add_common_arguments(p)
    p.add_argument("--vehicle-link", metavar="URL",
                   help="drive the vehicle on this MAVLink link (udpin:127.0.0.1:14550, "
                        "tcp:HOST:5760, /dev/ttyACM0,57600) instead of the Zenoh keys")
    args = p.parse_args(argv)
    if args.vehicle_link is not None:
        try:
            check_link_url(args.vehicle_link)
        except ProtocolError as exc:
            setup_logging("ugv_planner", args.log_level).error("--vehicle-link %s", exc)
            return ExitCode.BAD_INPUT

    def body(ctx: Process) -> int:
        check_links(ctx.scenario)
        vehicle = None if args.vehicle_link is None else VehicleLink(args.vehicle_link, ctx.log)
        return PlannerShell(ctx.session, ctx.scenario, ctx.keys, ctx.stop, ctx.log,
                            vehicle).run()

    return run_process("ugv_planner", args, body)


def check_links(scenario: Scenario) -> None:
    """Refuse (exit 2) the links the processes do not apply yet, rather than ignore them."""
    links = scenario.links
    if not (links.command.perfect and links.uav_pose.perfect):
        raise ScenarioError("links.command and links.uav_pose are applied only in-process "
                            "so far (cosim run --inprocess, cosim sweep)")
    if scenario.timing.mode == "realtime" and not links.perfect:
        raise ScenarioError("links.* are applied in lockstep and in-process only so far")


class PlannerShell:
    """Wires the planner core to Zenoh and the UGV's MAVLink link."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger,
                 vehicle: VehicleLink | None = None) -> None:
        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.planner = make_planner(scenario)
        # lockstep: the seeded link model where the frame is consumed (protocol/links.py)
        self.links = None if scenario.links.perfect else PlannerLinks(scenario)
        self.link = UgvLink(session, keys, scenario.map.dt, log, vehicle)
        # BLOCK: recorders must get every decision (DROP loses samples in bursts)
        self.plan_pub = session.declare_publisher(
            keys.ugv_plan, congestion_control=zenoh.CongestionControl.BLOCK)
        self.observer_key = keys.alive("uav_observer")
        self.observer_seen = False
        self.first_frame_at = 0.0
        self.failsafe_reason = ""
        self.last_tick = -1

    def run(self) -> int:
        watch = LivelinessWatch(self.session, self.keys.alive_all)
        try:
            if not self.link.arm(self.stop, timeout=60.0):
                return ExitCode.STOPPED if self.stop.is_set() else ExitCode.PEER_UNAVAILABLE
            # world_sim starts when this token appears: first make sure the observer is
            # seen (a seen token means a link, so frame 0's tracks are not missed).
            if not watch.wait_for([self.observer_key], OBSERVER_WAIT):
                self.log.warning("no observer after %.0f s; going live without", OBSERVER_WAIT)
            token = self.session.liveliness().declare_token(self.keys.alive("ugv_planner"))
            self.log.info("armed; planning (%s, %s)", self.scenario.planner.name,
                          self.scenario.timing.mode)
            if self.scenario.timing.mode == "lockstep":
                self._lockstep(watch)
            else:
                self._realtime(watch)
            token.undeclare()  # type: ignore[no-untyped-call]
            self.link.disarm()
        finally:
            self.log.info("counts %s", {**self.link.counts, **self.link.inbox.dropped,
                                        "peak_rss_mib": peak_rss_mib()})
            watch.undeclare()
            self.link.close()
        return ExitCode.SUCCESS

    def _lockstep(self, watch: LivelinessWatch) -> None:
        """Answer each telemetry frame with the plan of the same frame's tracks."""
        timing = self.scenario.timing
        period = self.scenario.map.dt / timing.speed_factor
        while not self.stop.is_set():
            self.link.pump(0.02)
            self._follow_observer(watch)
            frame = self.link.oldest_telemetry_after(self.last_tick)
            if frame is None:
                continue
            tick, state, arrived = frame
            tracks = self.link.tracks.get(tick)
            if tracks is not None:
                self._plan_over_links(tracks, state, tick)
            elif self._observer_lost(watch):
                # Without an observer the episode runs at wall time, so one can come back.
                self.stop.wait(max(0.0, arrived + period - time.monotonic()))
                self._failsafe(tick, "observer lost")
            elif time.monotonic() - arrived > LOCKSTEP_TRACK_WAIT * timing.lockstep_timeout:
                self._failsafe(tick, "tracks stale")

    def _realtime(self, watch: LivelinessWatch) -> None:
        """Plan as soon as newer tracks arrive, and at least once per frame period."""
        timing = self.scenario.timing
        period = self.scenario.map.dt / timing.speed_factor
        deadline = time.monotonic() + period
        planned = -1  # tick of the newest track list planned on
        while not self.stop.is_set():
            self.link.pump(max(0.0, deadline - time.monotonic()))
            self._follow_observer(watch)
            tracks = self.link.newest_tracks()
            fresh = tracks is not None and tracks[0].tick > planned
            newest = self.link.newest_telemetry()
            if newest is None or (not fresh and time.monotonic() < deadline):
                continue
            deadline = time.monotonic() + period
            tick, state, arrived = newest
            now = time.monotonic()
            if self.link.vehicle_lost():
                self._failsafe(tick, "vehicle heartbeat lost")
            elif (now - arrived) * timing.speed_factor > timing.telemetry_stale:
                self._failsafe(tick, "telemetry stale")
            elif self._observer_lost(watch):
                self._failsafe(tick, "observer lost")
            elif tracks is None or (now - tracks[1]) * timing.speed_factor > timing.tracks_stale:
                self._failsafe(tick, "tracks stale")
            else:
                planned = tracks[0].tick
                self._plan(tracks[0], state, tick)

    def _plan_over_links(self, tracks: TrackList, state: VehicleState, tick: int) -> None:
        if self.links is None:
            self._plan(tracks, state, tick)
            return
        got, own, reason = self.links.plan_inputs(tracks, state, tick * self.scenario.map.dt)
        if got is None or own is None:
            self._failsafe(tick, reason)
        else:
            self._plan(got, own, tick)

    def _follow_observer(self, watch: LivelinessWatch) -> None:
        if not watch.is_alive(self.observer_key):
            self.link.forget_track_source()

    def _observer_lost(self, watch: LivelinessWatch) -> bool:
        """The observer's token went away after it was seen, or never came within
        OBSERVER_GRACE of the first frame (at start its token may reach this process a
        moment after world_sim, which waited for it, sent frame 0)."""
        alive = watch.is_alive(self.observer_key)
        self.observer_seen = self.observer_seen or alive
        now = time.monotonic()
        self.first_frame_at = self.first_frame_at or now
        return not alive and (self.observer_seen or now - self.first_frame_at > OBSERVER_GRACE)

    def _plan(self, tracks: TrackList, state: VehicleState, tick: int) -> None:
        if self.failsafe_reason:
            self.log.warning("failsafe cleared at tick %d: resuming", tick)
            self.failsafe_reason = ""
        command, plan = self.planner.plan(tracks, state, tick, tick * self.scenario.map.dt)
        self._send(command, plan)

    def _failsafe(self, tick: int, reason: str) -> None:
        if reason != self.failsafe_reason:
            self.log.warning("failsafe at tick %d: %s, commanding a stop", tick, reason)
            self.failsafe_reason = reason
        t = tick * self.scenario.map.dt
        self._send(VelocityCommand(tick, t, 0.0, 0.0), PlanState(tick, t, 0, case=-1))

    def _send(self, command: VelocityCommand, plan: PlanState) -> None:
        self.link.send_setpoint(command)
        self.plan_pub.put(encode(dataclasses.replace(plan, stamp_ns=time.time_ns())))
        self.last_tick = command.tick
        self.link.forget_through(command.tick)


if __name__ == "__main__":
    raise SystemExit(main())
