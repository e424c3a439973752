"""uav-observer process: the helper drone's perception. Truth + own pose in, track lists out.

With ``--platform ugv`` it is the robot's own perception instead, on the UGV's side
(uav_observer.shell.ugv_side): the onboard sensor, fused with the drone's list, on
``ugv/tracks``.

The sensor model sees only what lies in the drone's footprint, computed from the drone's
pose. By default that is the simulated UAV's MAVLink telemetry on ``uav/mavlink``; with
``--uav-link URL`` a real drone's live MAVLink link, with ``--uav-tlog FILE`` a recorded
flight replayed in simulation time (``uav_observer.shell.uav_source``). In ``lockstep``
mode every truth frame is processed in order with the pose of the same frame (a real
drone's poses carry no frame: the newest is used, without waiting); in ``realtime`` mode
only the newest frame, with the newest pose. In lockstep a frame comes again when world_sim
got no setpoint for it (a link dropped while a process was stopped): a frame already
answered is not processed twice, its track list goes out again (the planner ignores a
list it had); the pose of a frame is waited for as long as it takes (logged after
:data:`POSE_WAIT`), since a wall-clock bound would change the run. ``links.uav_pose`` is
applied in lockstep to the pose of each frame before the sensor frame is placed
(protocol.links.PoseLink, as in-process); ``links.tracks`` in realtime on the track
lists' sending side.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from typing import TYPE_CHECKING

import zenoh

from protocol.codec import decode, encode
from protocol.errors import CosimError, ExitCode, ProtocolError
from protocol.fleet import is_fleet
from protocol.fleet_processes import drone_seat, node_name
from protocol.keys import RunKeys
from protocol.links import PoseLink
from protocol.maps import mapping_on
from protocol.messages import TrackList, VehicleState, WorldTruth
from protocol.scenario import Scenario
from protocol.shell.link_shim import LinkShim, shim_put
from protocol.shell.process import (
    Process,
    add_common_arguments,
    bad_link_url,
    peak_rss_mib,
    run_process,
)
from protocol.shell.session import Inbox, SharedStep, take
from protocol.shell.terrain import fetch_terrain
from protocol.shell.trace import TRACE, frame, mark
from protocol.shell.world_end import WorldEnd
from uav_observer.shell.detections import ExternalDetections
from uav_observer.shell.uav_source import (
    PoseBook,
    UavPoseSource,
    add_uav_source_arguments,
    open_uav_source,
)
from uav_observer.shell.ugv_side import NODE, UgvObserverShell

if TYPE_CHECKING:
    from uav_observer.shell.survey import SurveyShell

__all__ = ["main"]

TRUTH_INBOX = 256
"""Truth frames waiting at most (a flood drops the oldest, counted)."""
POSE_WAIT = 0.5
"""Lockstep: after this long (s) without the simulated UAV's pose of a truth frame, say so
(and count it); the frame still waits for it. Realtime does not wait."""


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="uav-observer", description=__doc__.splitlines()[0])
    add_common_arguments(p)
    add_uav_source_arguments(p)
    p.add_argument("--detections", choices=["simulated", "external"], default="simulated",
                   help="simulated: the sensor model on world/truth (default); external: "
                        "track a detector's frames on uav/detections")
    p.add_argument("--platform", choices=["uav", "ugv"], default="uav",
                   help="uav: the drone's perception on uav/tracks (default); ugv: the "
                        "robot's own (onboard.platforms onboard or fused) on ugv/tracks")
    p.add_argument("--vehicle", metavar="ID", default="",
                   help="in a fleet scenario: be drone ID's observer (uav/ID/...), or with "
                        "--platform ugv fuse the lists of UGV ID's drones onto ugv/ID/tracks "
                        "(docs/guide/fleet.md)")
    args = p.parse_args(argv)
    if args.platform == "ugv":
        name = node_name(NODE, args.vehicle)
        return run_process(name, args, lambda ctx: _robot_side(ctx, args))
    if bad_link_url("uav_observer", args.log_level, "--uav-link", args.uav_link):
        return ExitCode.BAD_INPUT

    def body(ctx: Process) -> int:
        scenario, keys = drone_seat(ctx.scenario, ctx.keys, args.vehicle)
        with ExitStack() as stack:
            # run on its own, it ends with the world_sim it serves (the launcher's SIGINT
            # comes after that anyway)
            world = stack.enter_context(WorldEnd(ctx.session, ctx.keys, ctx.stop))
            source = stack.enter_context(open_uav_source(args, ctx.session, keys, scenario))
            shell = ObserverShell(ctx.session, scenario, keys, ctx.stop, ctx.log, source)
            shell.node = node_name("uav_observer", args.vehicle)
            if args.detections == "external":
                shell.external = stack.enter_context(
                    ExternalDetections(ctx.session, ctx.keys, ctx.scenario))
                from uav_observer.observer import TrackerObserver

                shell.observer = TrackerObserver(ctx.scenario)
            code = shell.run()
            return code if world.status is None else world.status

    return run_process(node_name("uav_observer", args.vehicle), args, body)


def _robot_side(ctx: Process, args: argparse.Namespace) -> int:
    """``--platform ugv``: the robot's own perception (uav_observer.shell.ugv_side)."""
    drone_only = [f for f, v in (("--uav-link", args.uav_link), ("--uav-tlog", args.uav_tlog),
                                 ("--detections external", args.detections == "external"))
                  if v]
    if drone_only:
        raise CosimError(f"--platform ugv: {drone_only[0]} is the drone's (its pose, its "
                         "detector); the robot's observer reads its own telemetry")
    if is_fleet(ctx.scenario) or args.vehicle:  # the fuser of one fleet UGV's drones
        from uav_observer.shell.fleet_fuser import run_fuser

        return run_fuser(ctx, args.vehicle)
    platforms = ctx.scenario.onboard.platforms
    if platforms == "drone":
        raise CosimError("onboard.platforms: 'drone' simulates no onboard sensor; "
                         '--platform ugv needs "onboard" or "fused"')
    with WorldEnd(ctx.session, ctx.keys, ctx.stop) as world:
        c = ctx.scenario.onboard
        blocked = c.occlusion or c.model == "lidar"
        terrain = (None if ctx.scenario.terrain.empty or not blocked
                   else fetch_terrain(ctx.session, ctx.keys, ctx.stop))
        code = UgvObserverShell(ctx.session, ctx.scenario, ctx.keys, ctx.stop, ctx.log,
                                terrain).run()
        return code if world.status is None else world.status


class ObserverShell:
    """Wires the observer core to Zenoh and to a source of the drone's pose."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger, source: UavPoseSource) -> None:
        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.source = source
        # the tracker's scipy and filterpy load here, not for --help
        from uav_observer.observer import make_observer

        self.observer = make_observer(scenario)
        self.inbox = Inbox(TRUTH_INBOX)
        self.book = PoseBook()
        self.pending: list[tuple[WorldTruth, float]] = []
        poses = getattr(source, "inbox", None)
        if isinstance(poses, Inbox):  # the simulated UAV's poses arrive on their own key
            poses.on_put = self._pose_arrived
        self.counts = {"truths": 0, "track_lists": 0, "dropped": 0, "pose_late": 0,
                       "repeated_truths": 0}
        self.answered: tuple[int, bytes] | None = None
        """Lockstep: the newest frame answered and its track list, to send again."""
        self.repeat = False
        """Lockstep: the answered frame came again since its list last went out."""
        self.pose_noted = -1
        """Lockstep: the newest tick whose late pose was logged."""
        self.external: ExternalDetections | None = None
        """A real detector's frames instead of the sensor model (--detections external)."""
        self.node = "uav_observer"
        """Its process name (a fleet drone's: ``uav_observer-<id>``)."""
        self.lockstep = scenario.timing.mode == "lockstep"
        self.pose_link = PoseLink(scenario) if self.lockstep else None
        self.tracks_link: LinkShim | None = None
        self._busy = SharedStep()
        """Held by whichever thread runs the step (the loop's or a subscriber's)."""
        self._put: Callable[[bytes], object] = lambda _payload: None
        self.survey: SurveyShell | None = None
        """The drone's map and density (uav.mode = "survey" or mapping.enabled)."""
        self._pose_used: VehicleState | None = None
        """The pose the last frame was placed with (None: none had arrived)."""

    def run(self) -> int:
        with ExitStack() as stack:
            stack.enter_context(self.session.declare_subscriber(self.keys.world_truth,
                                                                self.inbox.callback))
            pub = stack.enter_context(self.session.declare_publisher(
                self.keys.uav_tracks, congestion_control=zenoh.CongestionControl.BLOCK,
                express=True))
            # source_info names this session, so the planner can tell its tracks from a
            # forger's
            source = zenoh.SourceInfo(pub.id, 0)
            # realtime: links.tracks on this, the sending side (lockstep: the planner's)
            put, self.tracks_link = shim_put(
                self.scenario, "tracks", lambda payload: pub.put(payload, source_info=source))
            stack.enter_context(self.session.liveliness().declare_token(
                self.keys.alive(self.node)))
            stack.callback(self._log_counts)
            if self.tracks_link is not None:
                stack.callback(self.tracks_link.close)
            if mapping_on(self.scenario.uav.mode, self.scenario.mapping.enabled):
                from uav_observer.shell.survey import SurveyShell

                self.survey = stack.enter_context(SurveyShell(
                    self.session, self.keys, self.scenario, self.stop))
            self.log.info("observing (%s perception, %s), pose source: %s",
                          "external detections" if self.external else
                          self.scenario.sensor.perception, self.scenario.timing.mode,
                          self.source)
            self._put = put
            self.inbox.direct = self._direct
            try:
                while not self.stop.is_set():
                    self.inbox.wait(0.005 if self.pending else 0.05)
                    with self._busy.lock:
                        self._step()
                    self._busy.raise_failure()
            finally:
                self.inbox.direct = None
        return ExitCode.SUCCESS

    def _step(self) -> None:
        """Take the frames that arrived and answer every one whose pose is here (under
        ``_busy``: on the loop's thread or, through :meth:`_direct`, a subscriber's)."""
        if TRACE:
            mark("step")
        self.pump(0.0)
        if not self.pending:  # keep the pose queue drained, also before frame 0
            self.book.add(self.source.poll(0.0))
        for truth, pose in self.ready(self.lockstep):
            tracks = self._update(truth, pose)
            if self.survey is not None:
                self.survey.frame(self._pose_used, tracks, truth)
            if TRACE:
                mark("updated")
            payload = encode(dataclasses.replace(
                tracks, stamp_ns=time.time_ns(), source_stamp_ns=truth.stamp_ns))
            if TRACE:
                mark("encoded")
                frame(truth.tick)  # before the put: what comes after is the next frame's
            self._put(payload)
            if TRACE:
                mark("put", truth.tick)
            self.counts["track_lists"] += 1
            self.answered, self.repeat = (truth.tick, payload), False
        if self.repeat and self.answered is not None:
            self.repeat = False
            self._put(self.answered[1])

    def _direct(self) -> bool:
        """On a subscriber's thread, as a sample arrives: the loop's step done here, so
        the track list goes out without waking the loop (one thread hand-over less on the
        frame's critical path); False when the loop is busy with it (it is then woken)."""
        return self._busy.attempt(self._stepped)

    def _stepped(self) -> bool:
        """The step, as :meth:`SharedStep.attempt` takes it: always done once it runs."""
        self._step()
        return True

    def _log_counts(self) -> None:
        external = self.external.counts if self.external is not None else {}
        feed = self.pose_link.feed if self.pose_link is not None else None
        links = {} if self.tracks_link is None else self.tracks_link.summary()
        if feed is not None:
            links.update({f"links_uav_pose_{k}": v for k, v in feed.summary().items()})
        survey = self.survey.counts if self.survey is not None else {}
        self.log.info("counts %s", {**self.counts, **external, **links, **survey,
                                    "pose_dropped": self.source.dropped,
                                    **self.inbox.dropped, "peak_rss_mib": peak_rss_mib()})

    def _update(self, truth: WorldTruth, pose: VehicleState) -> TrackList:
        self._pose_used = pose
        if self.external is None and self.pose_link is not None:
            return self._update_over_pose_link(truth, pose)
        if self.external is None:
            return self.observer.update(truth.obstacles, pose, truth.tick, truth.t)
        from uav_observer.observer import TrackerObserver

        assert isinstance(self.observer, TrackerObserver)
        return self.observer.update_external(self.external.frames(pose), truth.tick, truth.t)

    def _update_over_pose_link(self, truth: WorldTruth, pose: VehicleState) -> TrackList:
        """Lockstep: place the frame with the newest pose ``links.uav_pose`` delivered;
        none yet: sense nothing (as compose.run.inprocess.observe)."""
        assert self.pose_link is not None
        sensed = self.pose_link.observe(truth.obstacles, pose, truth.t)
        self._pose_used = None if sensed is None else sensed[1]
        if sensed is not None:
            return self.observer.update(sensed[0], sensed[1], truth.tick, truth.t)
        from uav_observer.observer import TrackerObserver

        if isinstance(self.observer, TrackerObserver):
            return self.observer.update_external((), truth.tick, truth.t)
        return self.observer.update((), pose, truth.tick, truth.t)

    def _pose_arrived(self) -> None:
        """On the pose subscriber's thread: a frame waiting for its pose (on the truth
        inbox, up to 5 ms) is answered now, here or by the loop, woken. The truth and the
        pose of a frame come through two subscribers, each with its own callback thread,
        so the truth is often queued first; acting only then keeps the loop asleep while
        no frame waits."""
        if self.pending and not (self.inbox.direct is not None and self._direct()):
            self.inbox.nudge()

    def pump(self, timeout: float) -> None:
        for item in take(self.inbox, timeout):
            if TRACE:
                mark("decode")
            try:
                truth = decode(item.payload, WorldTruth)
                if TRACE:
                    mark("decoded")
                if self._seen(truth.tick):
                    continue
                self.pending.append((truth, time.monotonic()))
                self.counts["truths"] += 1
            except ProtocolError as exc:
                self.counts["dropped"] += 1
                self.log.warning("dropped a sample on %s: %s", item.key, exc)

    def _seen(self, tick: int) -> bool:
        """Lockstep: a frame already answered or waiting (sent again); the answered
        newest one makes its list go out again."""
        if not self.lockstep:
            return False
        answered = -1 if self.answered is None else self.answered[0]
        if tick > answered and all(t.tick != tick for t, _ in self.pending):
            return False
        self.counts["repeated_truths"] += 1
        self.repeat = self.repeat or tick == answered
        return True

    def ready(self, lockstep: bool) -> list[tuple[WorldTruth, VehicleState]]:
        """Truth frames to process now, each with the drone pose to use."""
        if not lockstep and self.pending:
            del self.pending[:-1]  # realtime: only the newest frame
        ready = []
        while self.pending:
            truth, arrived = self.pending[0]
            if TRACE:
                mark("pose")
            pose = self._pose_for(truth, arrived, lockstep)
            if TRACE:
                mark("posed")
            if pose is None:
                break
            ready.append((truth, pose))
            self.pending.pop(0)
        return ready

    def _pose_for(self, truth: WorldTruth, arrived: float, lockstep: bool
                  ) -> VehicleState | None:
        """The pose of ``truth``'s frame, else the newest (lockstep: after POSE_WAIT)."""
        self.book.add(self.source.poll(truth.t))
        pose = self.book.at(truth.tick)
        if pose is not None or self.book.newest is None:
            return pose
        if lockstep and self.book.timed:
            if time.monotonic() - arrived >= POSE_WAIT and self.pose_noted < truth.tick:
                self.pose_noted = truth.tick
                self.counts["pose_late"] += 1
                self.log.warning("waiting for the UAV pose of tick %d (lockstep does not "
                                 "go on without it)", truth.tick)
            return None
        return self.book.newest


if __name__ == "__main__":
    raise SystemExit(main())
