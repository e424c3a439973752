"""ugv-planner process: the companion computer. Tracks + own telemetry in, MAVLink setpoints out.

It arms the UGV (COMMAND_LONG, waits for the COMMAND_ACK) before it declares itself
alive, then streams one SET_POSITION_TARGET_LOCAL_NED per frame. In ``lockstep`` mode it
answers frame k (its telemetry) with the plan for frame k's tracks; in ``realtime`` mode
it plans as soon as newer tracks arrive, and at least once per frame. It commands a stop
while :func:`ugv_planner.failsafe.failsafe_reason` gives a reason (observer lost, tracks
or telemetry stale) and resumes when it gives none; in lockstep it never does (a wall-clock
stall must not change the run): it waits for frame k's tracks, logging why, and sends frame
k's setpoint again when world_sim publishes frame k again (the setpoint was lost on a
link that dropped). It never subscribes to ``world/truth``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import threading
import time
from collections.abc import Sequence
from contextlib import ExitStack
from typing import Any

import zenoh

from protocol.codec import encode
from protocol.errors import ExitCode, NoGlobalPath
from protocol.fleet_processes import UgvSeat, fleet_seat, node_name, own_view
from protocol.keys import RunKeys
from protocol.links import PlannerLinks, planner_side
from protocol.maps import mapping_on
from protocol.messages import PlanState, TrackList, VehicleState, VelocityCommand
from protocol.plausibility import obstacle_limits, ugv_limits
from protocol.scenario import Scenario
from protocol.shell.link_shim import shim_put
from protocol.shell.process import (
    Process,
    add_common_arguments,
    argument_type,
    bad_link_url,
    peak_rss_mib,
    run_process,
)
from protocol.shell.session import LivelinessWatch, SharedStep
from protocol.shell.signing_key import read_key
from protocol.shell.terrain import fetch_terrain
from protocol.shell.trace import TRACE, frame, mark
from protocol.shell.world_end import WorldEnd
from protocol.signing import Signing
from ugv_planner.drone_path import DroneMapPlanner
from ugv_planner.failsafe import (
    FailsafeConfig,
    FailsafeLatch,
    LatchChange,
    ObserverPresence,
    held_while_blind,
    lockstep_wait_reason,
)
from ugv_planner.failsafe import failsafe_reason as decide
from ugv_planner.registry import make_planner, make_planner_on
from ugv_planner.shell.drone_map import SurveyFeed
from ugv_planner.shell.link import UgvLink
from ugv_planner.shell.vehicle_link import VehicleLink

__all__ = ["main"]

TELEMETRY_WAIT = 0.005
"""Realtime: seconds a fresh track list waits for the telemetry of its own frame."""
REPLAN_PERIODS = 1.5
"""Realtime: without fresh tracks the planner replans after this many frame periods; a
whole period would fall due just as the next frame's tracks arrive and answer that frame
with the old ones."""
OBSERVER_WAIT = 5.0
"""Seconds the planner waits, once armed, to see the observer before it goes live."""


def build_planner(scenario: Scenario, session: zenoh.Session, keys: RunKeys,
                  stop: threading.Event) -> Any:
    """The planner on the drone's map (``global_path.map = "drone"``: it never reads the
    true terrain), on the true map served on ``world/terrain``, or on none."""
    if scenario.global_path.map == "drone":
        return DroneMapPlanner(scenario)
    if scenario.terrain.empty and not scenario.global_path.enabled:
        return make_planner(scenario)
    return make_planner_on(scenario, fetch_terrain(session, keys, stop))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="ugv-planner", description=__doc__.splitlines()[0])
    add_common_arguments(p)
    p.add_argument("--vehicle-link", metavar="URL",
                   help="drive the vehicle on this MAVLink link (udpin:127.0.0.1:14550, "
                        "tcp:HOST:5760, /dev/ttyACM0,57600) instead of the Zenoh keys")
    p.add_argument("--mavlink-key", type=argument_type(read_key), metavar="FILE",
                   help="MAVLink 2 signing key (32 bytes, or 64 hex digits; mode 0600): sign "
                        "every setpoint and command (default: unsigned)")
    p.add_argument("--vehicle", metavar="ID", default="",
                   help="in a fleet scenario: plan for UGV ID, on its keys, with its "
                        "[[ugvs]] settings (docs/guide/fleet.md)")
    args = p.parse_args(argv)
    if bad_link_url("ugv_planner", args.log_level, "--vehicle-link", args.vehicle_link):
        return ExitCode.BAD_INPUT

    def body(ctx: Process) -> int:
        seat = fleet_seat(ctx.scenario, ctx.keys, args.vehicle)
        vehicle = None if args.vehicle_link is None else VehicleLink(args.vehicle_link, ctx.log)
        try:
            shell = PlannerShell(ctx.session, ctx.scenario, ctx.keys, ctx.stop, ctx.log,
                                 vehicle, seat)
        except NoGlobalPath as exc:
            ctx.log.error("%s", exc)
            return ExitCode.NO_GLOBAL_PATH
        if args.mavlink_key is not None:
            shell.link.sign_with(Signing(args.mavlink_key))
        # run on its own, it ends with the world_sim it serves
        with WorldEnd(ctx.session, ctx.keys, ctx.stop) as world:
            try:
                code = shell.run()
            except NoGlobalPath as exc:  # on the drone's map, found once it has come
                ctx.log.error("%s", exc)
                return ExitCode.NO_GLOBAL_PATH
        return code if world.status is None else world.status

    name = node_name("ugv_planner", args.vehicle) if args.vehicle else "ugv_planner"
    return run_process(name, args, body)


class PlannerShell:
    """Wires the planner core and its failsafe to Zenoh and the UGV's MAVLink link."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger,
                 vehicle: VehicleLink | None = None, seat: UgvSeat | None = None) -> None:
        if seat is not None:  # a fleet UGV: its own scenario and keys from here on
            scenario, keys = seat.scenario, seat.keys
        self.seat = seat
        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.planner = build_planner(scenario, session, keys, stop)
        # lockstep: the seeded link model where the frame is consumed (protocol/links.py);
        # realtime: links.command on the setpoints' sending side (protocol/shell/link_shim.py)
        lockstep = scenario.timing.mode == "lockstep"
        self.links = PlannerLinks(scenario) if lockstep else None
        platforms = scenario.onboard.platforms
        self.link = UgvLink(session, keys, scenario.map.dt, log, vehicle,
                            (ugv_limits(scenario), obstacle_limits(scenario)),
                            keys.planner_tracks(platforms) if seat is None else seat.tracks_key)
        if seat is not None:
            self.link.system = seat.system
            self.link.speak_as(seat.planner_system)
        self.link.put_setpoint, self.command_link = shim_put(scenario, "command",
                                                             self.link.put_setpoint)
        # realtime: the observer's side held the tracks; their age is the sender's stamp's
        self.link.tracks_aged_by_stamp = not (lockstep or
                                              planner_side(scenario).links.tracks.perfect)
        self.observer_key = keys.alive(seat.observer if seat is not None else
                                       "uav_observer" if platforms == "drone" else "ugv_observer")
        self.node = "ugv_planner" if seat is None else seat.node
        self.failsafe = FailsafeConfig.from_timing(scenario.timing)
        self.presence = ObserverPresence()
        self.latch = FailsafeLatch()
        self.last_tick = -1
        self.last_sent: tuple[VelocityCommand, float] | None = None
        """Lockstep: the newest setpoint and when it went (monotonic s), to send again."""
        self.waiting = ""
        """Lockstep: the reason logged for the frame waited on ('' while none is)."""
        self.counts = {"lockstep_waits": 0, "resent_setpoints": 0, "blind_holds": 0}
        self.survey = (SurveyFeed(session, keys, scenario, log, self.link.inbox)
                       if mapping_on(scenario.uav.mode, scenario.mapping.enabled) else None)
        """The drone's map and density (uav/map, uav/density) when the observer makes them."""
        self._busy = SharedStep()
        """Held by whichever thread runs a lockstep step (the loop's or a subscriber's)."""

    def run(self) -> int:
        with ExitStack() as stack:
            stack.callback(self._close)
            # BLOCK: recorders must get every decision (DROP loses samples in bursts)
            self.plan_pub = stack.enter_context(self.session.declare_publisher(
                self.keys.ugv_plan, congestion_control=zenoh.CongestionControl.BLOCK))
            watch = stack.enter_context(LivelinessWatch(self.session, self.keys.alive_all))
            if self.survey is not None:
                stack.enter_context(self.survey)
            if not self.link.arm(self.stop, timeout=60.0):
                return ExitCode.STOPPED if self.stop.is_set() else ExitCode.PEER_UNAVAILABLE
            # world_sim starts when this token appears: first make sure the observer is
            # seen (a seen token means a link, so frame 0's tracks are not missed).
            if not watch.wait_for([self.observer_key], OBSERVER_WAIT):
                self.log.warning("no observer after %.0f s; going live without", OBSERVER_WAIT)
            with self.session.liveliness().declare_token(self.keys.alive(self.node)):
                self.log.info("armed; planning (%s, %s)", self.scenario.planner.name,
                              self.scenario.timing.mode)
                if self.failsafe.lockstep:
                    self._lockstep(watch)
                else:
                    self._realtime(watch)
            self.link.disarm()
        return ExitCode.SUCCESS

    def _close(self) -> None:
        if self.command_link is not None:
            self.command_link.close()
        survey = self.survey.counts if self.survey is not None else {}
        self.log.info("counts %s", {**self.link.counts, **self.counts,
                                    **self.link.inbox.dropped, **survey,
                                    **self._link_counts(), "peak_rss_mib": peak_rss_mib()})
        self.link.close()

    def _link_counts(self) -> dict[str, int]:
        """``links_<name>_*``: lockstep's track and telemetry feeds, realtime's command side."""
        counts = self.command_link.summary() if self.command_link is not None else {}
        for name in ("tracks", "telemetry"):
            feed = getattr(self.links, name, None)
            if feed is not None:
                counts.update({f"links_{name}_{k}": v for k, v in feed.summary().items()})
        return counts

    def _observer_lost(self, watch: LivelinessWatch, now: float) -> bool:
        alive = watch.is_alive(self.observer_key)
        if not alive:
            self.link.forget_track_source()
        self.presence = self.presence.update(alive, now)
        return self.presence.lost(alive, now, self.failsafe.observer_grace)

    def _lockstep(self, watch: LivelinessWatch) -> None:
        """Answer each telemetry frame with the plan of the same frame's tracks.

        On Zenoh, a frame whose telemetry and tracks are both here is answered on the
        thread of the subscriber that brought the second of them (:meth:`_direct`),
        without waking this loop; the loop does the rest (failsafe, pacing) under the
        same lock."""
        direct = self.link.vehicle is None
        if direct:
            self.link.inbox.direct = lambda: self._direct(watch)
        try:
            while not self.stop.is_set():
                if direct:
                    self.link.inbox.wait(0.02)
                    with self._busy.lock:
                        self.link.pump(0.0)
                        self._lockstep_frame(watch)
                    self._busy.raise_failure()
                else:
                    self.link.pump(0.02)
                    self._lockstep_frame(watch)
        finally:
            self.link.inbox.direct = None

    def _lockstep_frame(self, watch: LivelinessWatch) -> bool:
        """Answer the oldest frame not answered yet, if it can be; False when it waits
        (for its tracks, or on a beat for the drone's map and density). Lockstep waits:
        it never stops the UGV on a wall-clock wait, it only says why it waits."""
        frame = self.link.oldest_telemetry_after(self.last_tick)
        if frame is None:
            if not watch.is_alive(self.observer_key):
                self.link.forget_track_source()
            self._resend_setpoint()
            return False
        tick, state, arrived = frame
        tracks = self.link.tracks.get(tick)
        if tracks is not None and self.survey is not None and not self.survey.ready(
                tick, watch.is_alive(self.observer_key)):
            return False
        now = time.monotonic()
        lost = self._observer_lost(watch, now)
        if tracks is not None:
            self._plan_over_links(tracks, state, tick)
            return True
        reason = lockstep_wait_reason(now, arrived, lost, self.failsafe)
        if reason is not None and reason != self.waiting:
            self.waiting = reason
            self.counts["lockstep_waits"] += 1
            self.log.warning("waiting for the tracks of tick %d: %s (lockstep does not stop "
                             "on a wall-clock wait)", tick, reason)
        return False

    def _resend_setpoint(self) -> None:
        """Frame k's telemetry came again after k was answered: world_sim has not got the
        setpoint (lost while a link was down); the same one goes again, once per copy."""
        frame = self.link.telemetry.get(self.last_tick)
        if self.last_sent is None or frame is None or frame[2] <= self.last_sent[1]:
            return
        command = self.last_sent[0]
        self.link.send_setpoint(command)
        self.last_sent = (command, time.monotonic())
        self.counts["resent_setpoints"] += 1

    def _direct(self, watch: LivelinessWatch) -> bool:
        """On a subscriber's thread, as a sample arrives: plan every frame whose
        telemetry and tracks are both here; False (the loop is woken) when the loop holds
        the lock or a frame lacks its tracks (the loop decides what that means)."""
        def frames() -> bool:
            if TRACE:
                mark("decode")
            self.link.pump(0.0)
            if TRACE:
                mark("decoded")
            while (frame := self.link.oldest_telemetry_after(self.last_tick)) is not None:
                if frame[0] not in self.link.tracks:
                    # the frame's telemetry came first, as it mostly does: nothing to do
                    # until its tracks come, and waking the loop only to find that out
                    # costs a thread's wake-up in the frame (the loop's own 20 ms wait
                    # still decides the failsafe); without an observer the loop decides
                    return watch.is_alive(self.observer_key)
                if not self._lockstep_frame(watch):
                    return False  # a beat's map is late: the loop, nudged, retries
            return True

        return self._busy.attempt(frames)

    def _realtime(self, watch: LivelinessWatch) -> None:
        """Plan as soon as newer tracks arrive (with their frame's telemetry, waited for
        up to TELEMETRY_WAIT), and at least every REPLAN_PERIODS frame periods."""
        period = self.scenario.map.dt / self.scenario.timing.speed_factor
        deadline = time.monotonic() + period
        planned = -1  # tick of the newest track list planned on
        waiting = math.inf  # until when fresh tracks wait for their frame's telemetry
        while not self.stop.is_set():
            self.link.pump(max(0.0, min(deadline, waiting) - time.monotonic()))
            tracks = self.link.newest_tracks()
            fresh = tracks is not None and tracks[0].tick > planned
            newest = self.link.newest_telemetry()
            if (fresh and tracks is not None and newest is not None
                    and newest[0] < tracks[0].tick):
                # tracks of frame k before its telemetry (another link, another thread):
                # planning now would answer frame k - 1 and leave k to the next deadline
                waiting = min(waiting, time.monotonic() + TELEMETRY_WAIT)
                if time.monotonic() < waiting:
                    continue
            waiting = math.inf
            if newest is None or (not fresh and time.monotonic() < deadline):
                if not watch.is_alive(self.observer_key):
                    self.link.forget_track_source()
                continue
            now = deadline = time.monotonic()
            deadline += REPLAN_PERIODS * period
            tick, state, arrived = newest
            reason = decide(now, None if tracks is None else tracks[1], arrived,
                            self._observer_lost(watch, now), self.failsafe,
                            self.link.vehicle_lost())
            if reason is not None:
                self._stop(tick, reason)
            elif tracks is not None:
                planned = tracks[0].tick
                self._plan(tracks[0], state, tick)

    def _plan_over_links(self, tracks: TrackList, state: VehicleState, tick: int) -> None:
        if self.links is None:
            self._plan(tracks, state, tick)
            return
        got, own, reason = self.links.plan_inputs(tracks, state, tick * self.scenario.map.dt)
        if got is None or own is None:
            self._stop(tick, reason)
        elif self.seat is not None:  # a fleet: its own body is among the drones' tracks
            self._plan(own_view(got, 0, [own], [self.seat.touch]), own, tick)
        else:
            self._plan(got, own, tick)

    def _plan(self, tracks: TrackList, state: VehicleState, tick: int) -> None:
        self.latch, change = self.latch.step("")
        if change is LatchChange.CLEARED:
            self.log.warning("failsafe cleared at tick %d: resuming", tick)
        if self.survey is not None:
            self.survey.deliver(self.planner, tick)
        if held_while_blind(self.scenario.planner, tracks):  # as in-process
            t = tick * self.scenario.map.dt
            self.counts["blind_holds"] += 1
            self._send(VelocityCommand(tick, t, 0.0, 0.0), PlanState.stopped(tick, t))
            return
        command, plan = self.planner.plan(tracks, state, tick, tick * self.scenario.map.dt)
        if TRACE:
            mark("planned")
            frame(tick)  # before the put: what comes after is the next frame's
        self._send(command, plan)

    def _stop(self, tick: int, reason: str) -> None:
        self.latch, change = self.latch.step(reason)
        if change is LatchChange.ENTERED:
            self.log.warning("failsafe at tick %d: %s, commanding a stop", tick, reason)
        t = tick * self.scenario.map.dt
        self._send(VelocityCommand(tick, t, 0.0, 0.0), PlanState.stopped(tick, t))

    def _send(self, command: VelocityCommand, plan: PlanState) -> None:
        if TRACE:
            mark("send", command.tick)
        self.link.send_setpoint(command)
        self.last_sent, self.waiting = (command, time.monotonic()), ""
        if TRACE:
            mark("put", command.tick)
        self.plan_pub.put(encode(dataclasses.replace(plan, stamp_ns=time.time_ns())))
        self.last_tick = command.tick
        self.link.forget_through(command.tick)
        if TRACE:
            mark("after", command.tick)


if __name__ == "__main__":
    raise SystemExit(main())
