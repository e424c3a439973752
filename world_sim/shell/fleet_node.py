"""world-sim on a fleet scenario: the FleetWorld core, every vehicle on its own keys.

``world-sim --scenario fleet.toml`` runs this instead of the one-vehicle shell
(world_sim/process.py). Each frame it puts every UGV's telemetry
(``ugv/<id>/mavlink/telemetry``) and every drone's pose (``uav/<id>/mavlink``), then one
``world/truth`` whose obstacles are everything a drone senses (the obstacles, then the
UGVs, unlabelled: world_sim.fleet_world.FleetWorld.bodies). In lockstep it advances only
when every running UGV's setpoint for the frame has come (``ugv/<id>/mavlink/command``,
each UGV its own autopilot: world_sim/shell/fleet_ports.py); the drones' track lists
reach the planners (directly, or fused by ``uav-observer --platform ugv --vehicle ID``),
whose setpoints therefore wait on them. As in the one-vehicle shell, a frame whose
setpoints have not all come goes out again every RESEND s, and the run ends with exit 5
after ``--give-up`` s of waiting. Each vehicle's events go out on
``world/events/<ugv id>`` (subscribe to ``world/events/*`` for all of them, the id in the
key); when every UGV's episode has ended, ``world/events`` gets the fleet's one final
event (goal reached when all reached theirs, else collision when any collided, else
timeout), which ends standalone peers as a one-vehicle episode's end does. The fleet's
trajectory digest (world_sim.fleet_world.FleetDigest) is logged at the end: the
in-process runner's for the same seed.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from contextlib import ExitStack

import msgpack
import zenoh

from protocol.codec import encode
from protocol.errors import ExitCode, ScenarioError
from protocol.fleet import uav_ids, ugv_ids
from protocol.fleet_processes import (
    refuse_processes,
    uav_system,
    ugv_system,
    vehicle_processes,
)
from protocol.keys import RunKeys
from protocol.messages import EventKind, VelocityCommand, WorldEvent, WorldTruth
from protocol.scenario import Scenario, to_dict
from protocol.shell.identity import Identity, IdentityWatch, impostor, scenario_digest
from protocol.shell.process import Process, peak_rss_mib
from protocol.shell.session import LivelinessWatch
from protocol.terrain import terrain_items, terrain_map
from world_sim.fleet_world import FleetDigest, FleetWorld
from world_sim.shell.fleet_ports import DronePort, UgvPort
from world_sim.shell.intake import LINK_POLL

__all__ = ["FLEET_END", "default_waits", "run_fleet"]

RESEND = 0.5
"""Wall seconds between publications of a frame whose setpoints have not all come."""
OWN_STALL = 0.25
"""A gap this long (s) between two polls is world_sim's own stall, not waiting."""
FLEET_END = {"success": EventKind.GOAL_REACHED, "collision": EventKind.COLLISION,
             "timeout": EventKind.TIMEOUT}
"""The fleet's outcome -> the kind of its final event on ``world/events``."""


class GaveUp(Exception):
    """Lockstep waited ``--give-up`` s for a frame's setpoints."""


def default_waits(scenario: Scenario) -> list[str]:
    """Every process of the fleet: one planner per UGV, one observer per drone, and a
    fuser per UGV that several drones serve (protocol.fleet_processes.vehicle_processes)."""
    return vehicle_processes(scenario)


def run_fleet(ctx: Process, args: argparse.Namespace) -> int:
    """world_sim's process body on a fleet scenario (world_sim.process.main)."""
    refused = [f for f, v in (("--mavlink-out", args.mavlink_out), ("--gcs", args.gcs),
                              ("--mavlink-key", args.mavlink_key)) if v]
    try:
        refuse_processes(ctx.scenario)
        if refused:
            raise ScenarioError(f"{refused[0]}: not built for a fleet yet (each UGV's "
                                "autopilot speaks only on its Zenoh keys)")
    except ScenarioError as exc:
        ctx.log.error("%s", exc)
        return ExitCode.BAD_INPUT
    waits = ([ctx.keys.alive(n) for n in args.wait_for.split(",") if n]
             if args.wait_for != "uav_observer,ugv_planner"
             else [ctx.keys.alive(n) for n in default_waits(ctx.scenario)])
    shell = FleetShell(ctx.session, ctx.scenario, ctx.keys, ctx.stop, ctx.log)
    shell.give_up = args.give_up
    return shell.run(waits, args.start_timeout)


class FleetShell:
    """Wires a :class:`FleetWorld` to Zenoh: one loop, no work in callbacks."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger) -> None:
        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.world = FleetWorld(scenario)
        self.ids = ugv_ids(scenario)
        self.bell = threading.Event()
        """Set by every UGV's command inbox: something to poll."""
        self.ugvs = [UgvPort(session, keys.of_vehicles(u), v, ugv_system(i), log, self.bell)
                     for i, (u, v) in enumerate(zip(self.ids, self.world.vehicles,
                                                    strict=True))]
        self.drones = [DronePort(session, keys.of_vehicles("", d), uav_system(j))
                       for j, d in enumerate(uav_ids(scenario))]
        block = zenoh.CongestionControl.BLOCK
        self._truth = session.declare_publisher(keys.world_truth, congestion_control=block,
                                                express=True)
        self._events = {u: session.declare_publisher(keys.vehicle_events(u),
                                                     congestion_control=block)
                        for u in self.ids}
        self._heartbeat_every = max(1, round(1.0 / scenario.map.dt))
        self.counts = {"lockstep_timeouts": 0, "resent_frames": 0}
        self.give_up = 60.0
        self.trajectory = FleetDigest()
        self.warned: set[Identity] = set()

    def run(self, waits: list[str], start_timeout: float) -> int:
        self.me = Identity(time.time_ns(), str(self.session.zid()),
                           scenario_digest(self.scenario))
        scenario_bytes = msgpack.packb(to_dict(self.scenario), use_bin_type=True)
        m = self.scenario.map
        terrain_bytes = encode(terrain_map(terrain_items(self.scenario.terrain,
                                                         self.scenario.seed, m.width,
                                                         m.height), m.width, m.height))
        k = self.keys
        with ExitStack() as stack:
            self.identities = stack.enter_context(IdentityWatch(self.session, k))
            stack.enter_context(self.session.liveliness().declare_token(self.me.key(k)))
            stack.enter_context(self.session.declare_queryable(
                k.world_scenario, lambda q: q.reply(k.world_scenario, scenario_bytes)))
            stack.enter_context(self.session.declare_queryable(
                k.world_terrain, lambda q: q.reply(k.world_terrain, terrain_bytes)))
            for port in self.ugvs:
                stack.enter_context(port.declare())
            stack.enter_context(self.session.liveliness().declare_token(k.alive("world_sim")))
            watch = stack.enter_context(LivelinessWatch(self.session, k.alive_all))
            stack.callback(self._log_counts)
            refused = self._start(watch, waits, start_timeout)
            if refused is not None:
                return refused
            try:
                return self._episode()
            except GaveUp:
                return ExitCode.PEER_UNAVAILABLE

    def _log_counts(self) -> None:
        total: dict[str, int] = dict(self.counts)
        for port in self.ugvs:
            for key, value in {**port.counts, "forged": port.authority.forged,
                               **port.intake.inbox.dropped}.items():
                total[key] = total.get(key, 0) + value
        self.log.info("counts %s", {**total, "peak_rss_mib": peak_rss_mib()})

    def _poll(self) -> list[tuple[int, VelocityCommand]]:
        """Every accepted setpoint waiting, with its UGV's index."""
        self.bell.clear()
        return [(i, c) for i, port in enumerate(self.ugvs) for c in port.intake.poll(0.0)]

    def _start(self, watch: LivelinessWatch, waits: list[str], start_timeout: float
               ) -> ExitCode | None:
        """Wait for ``waits`` to be alive, answering arming meanwhile."""
        self.log.info("run %s: waiting for %d processes", self.keys.run, len(waits))
        deadline = time.monotonic() + start_timeout
        while not impostor(self.identities, self.me, self.warned, self.log):
            if watch.wait_for(waits, 0.05):
                return None
            self._poll()
            if self.stop.is_set():
                return ExitCode.STOPPED
            if time.monotonic() > deadline:
                missing = sorted(set(waits) - watch.alive())
                self.log.error("not alive after %.0f s: %s", start_timeout, missing)
                return ExitCode.PEER_UNAVAILABLE
        return ExitCode.BAD_INPUT

    def _episode(self) -> int:
        s = self.scenario
        self.log.info("starting %s (fleet of %d UGVs and %d drones, lockstep, seed %d)",
                      s.name, len(self.ugvs), len(self.drones), s.seed)
        world = self.world
        self.trajectory.frame(world.truth)
        while not world.done and not self.stop.is_set():
            if impostor(self.identities, self.me, self.warned, self.log):
                return ExitCode.BAD_INPUT
            self._publish()
            tick, t = world.truth.tick, world.truth.t
            got = self._await_setpoints()
            commands = [None if world.outcomes[i] is not None else
                        port.deliver(got.get(i), tick, t) for i, port in enumerate(self.ugvs)]
            truth, events = world.step(commands)
            self.trajectory.frame(truth)
            self.trajectory.events(events)
            for i, event in events:
                self._events[self.ids[i]].put(encode(event))
                self.log.info("event %s %s tick %d obstacle %d waypoint %d", self.ids[i],
                              event.kind, event.tick, event.obstacle_id, event.waypoint_index)
        if self.stop.is_set():
            return ExitCode.STOPPED
        self._publish()
        return self._end()

    def _end(self) -> int:
        world, truth = self.world, self.world.truth
        outcomes = [str(o) for o in world.outcomes]
        fleet = ("success" if set(outcomes) == {"success"} else
                 "collision" if "collision" in outcomes else "timeout")
        end = WorldEvent(truth.tick, truth.t, time.time_ns(), FLEET_END[fleet])
        self.session.put(self.keys.world_events, encode(end))
        self.stop.wait(0.2)  # let the last frame and events leave before the session closes
        for i, o in enumerate(outcomes):
            self.log.info("vehicle %s outcome %s at t=%.1f s path_length=%.2f m%s",
                          self.ids[i], o, world.end_time[i], world.path_length[i],
                          f" hit={world.collided_with[i]}" if world.collided_with[i] else "")
        self.log.info("outcome %s at t=%.1f s", fleet, truth.t)
        self.log.info("fleet digest %s", self.trajectory.hexdigest())
        return ExitCode.of_outcome(fleet)

    def _publish(self) -> None:
        """Every vehicle's telemetry, then the frame's truth."""
        truth = self.world.truth
        beat = truth.tick % self._heartbeat_every == 0
        for i, port in enumerate(self.ugvs):
            port.publish(truth.ugvs[i], truth.tick, truth.t, beat)
        for j, drone in enumerate(self.drones):
            drone.publish(truth.uavs[j], truth.t, beat)
        self._truth.put(encode(WorldTruth(truth.tick, truth.t, time.time_ns(),
                                          self.world.bodies(), truth.ugvs[0], truth.uavs[0],
                                          truth.waypoint_index[0])))

    def _await_setpoints(self) -> dict[int, VelocityCommand]:
        """Frame k's setpoint of every running UGV, waited for as long as it takes (what
        came, on a stop); raises :class:`GaveUp` after ``give_up`` s of waiting."""
        tick = self.world.truth.tick
        wanted = {i for i, o in enumerate(self.world.outcomes) if o is None}
        got: dict[int, VelocityCommand] = {}
        waited, last, logged, resend = 0.0, time.monotonic(), 0.0, RESEND
        while not self.stop.is_set():
            got.update((i, c) for i, c in self._poll() if c.tick == tick and i in wanted)
            if len(got) == len(wanted):
                return got
            self.bell.wait(LINK_POLL)
            now = time.monotonic()
            waited += min(now - last, OWN_STALL)
            last = now
            if waited >= resend:
                resend = waited + RESEND
                self.counts["resent_frames"] += 1
                self._publish()
            if waited - logged >= self.scenario.timing.lockstep_timeout:
                logged = waited
                self._log_wait(tick, waited, sorted(self.ids[i] for i in wanted - set(got)))
        return got

    def _log_wait(self, tick: int, waited: float, missing: list[str]) -> None:
        self.counts["lockstep_timeouts"] += 1
        if waited >= self.give_up:
            self.log.error("no setpoint for tick %d from %s after %.0f s (--give-up): "
                           "ending the run", tick, ", ".join(missing), waited)
            raise GaveUp
        self.log.warning("no setpoint for tick %d from %s after %.1f s: waiting; lockstep "
                         "does not step without them", tick, ", ".join(missing), waited)
