"""uav-observer process: the helper drone's perception. Truth + own pose in, track lists out.

The sensor model sees only what lies in the drone's footprint, computed from the pose
the drone reports over MAVLink (``uav/mavlink``), so a real drone's telemetry can drive
it. In ``lockstep`` mode every truth frame is processed in order with the pose of the
same frame; in ``realtime`` mode only the newest frame, with the newest pose.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import threading
import time
from collections.abc import Sequence

import zenoh

from protocol.codec import decode, encode
from protocol.errors import CosimError, ProtocolError
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkParser, state_from, tick_of
from protocol.messages import VehicleState, WorldTruth
from protocol.scenario import Scenario
from protocol.session import Inbox, zenoh_config
from protocol.shell import (
    add_common_arguments,
    install_stop_handlers,
    resolve_scenario,
    setup_logging,
    transport_options,
)
from uav_observer.observer import make_observer

__all__ = ["main"]

POSE_WAIT = 0.5
"""Lockstep: how long (s) a truth frame waits for the drone pose of the same frame."""


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="uav-observer", description=__doc__.splitlines()[0])
    add_common_arguments(p)
    args = p.parse_args(argv)
    log = setup_logging("uav_observer", args.log_level)
    stop = install_stop_handlers()
    keys = RunKeys(args.run)
    try:
        with zenoh.open(zenoh_config(transport_options(args))) as session:
            scenario = resolve_scenario(args, session, keys, stop)
            return ObserverShell(session, scenario, keys, stop, log).run()
    except CosimError as exc:
        log.error("%s", exc)
        return 2


class ObserverShell:
    """Wires the observer core to Zenoh."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, keys: RunKeys,
                 stop: threading.Event, log: logging.Logger) -> None:
        self.session, self.scenario, self.keys, self.stop, self.log = (
            session, scenario, keys, stop, log)
        self.observer = make_observer(scenario)
        self.inbox = Inbox()
        self.parser = MavlinkParser()
        self.poses: dict[int, VehicleState] = {}
        self.pending: list[tuple[WorldTruth, float]] = []
        self.counts = {"truths": 0, "track_lists": 0, "dropped": 0, "pose_late": 0}

    def run(self) -> int:
        subs = [self.session.declare_subscriber(self.keys.world_truth, self.inbox.callback),
                self.session.declare_subscriber(self.keys.uav_mavlink, self.inbox.callback)]
        pub = self.session.declare_publisher(
            self.keys.uav_tracks, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        token = self.session.liveliness().declare_token(self.keys.alive("uav_observer"))
        self.log.info("observing (%s perception, %s)", self.scenario.sensor.perception,
                      self.scenario.timing.mode)
        lockstep = self.scenario.timing.mode == "lockstep"
        try:
            while not self.stop.is_set():
                self._pump(0.05)
                for truth, pose in self._ready(lockstep):
                    tracks = self.observer.update(truth.obstacles, pose, truth.tick, truth.t)
                    pub.put(encode(dataclasses.replace(
                        tracks, stamp_ns=time.time_ns(), source_stamp_ns=truth.stamp_ns)))
                    self.counts["track_lists"] += 1
        finally:
            self.log.info("counts %s", self.counts)
            token.undeclare()  # type: ignore[no-untyped-call]
            for sub in subs:
                sub.undeclare()  # type: ignore[no-untyped-call]
        return 0

    def _pump(self, timeout: float) -> None:
        first = self.inbox.get(timeout)
        for item in ([first] if first else []) + self.inbox.drain():
            try:
                if item.key == self.keys.world_truth:
                    self.pending.append((decode(item.payload, WorldTruth), time.monotonic()))
                    self.counts["truths"] += 1
                else:
                    self._on_mavlink(self.parser.parse(item.payload))
            except ProtocolError as exc:
                self.counts["dropped"] += 1
                self.log.warning("dropped a sample on %s: %s", item.key, exc)

    def _on_mavlink(self, messages: list[object]) -> None:
        by_type = {m.get_type(): m for m in messages}  # type: ignore[attr-defined]
        position = by_type.get("LOCAL_POSITION_NED")
        if position is not None:
            tick = tick_of(position.time_boot_ms, self.scenario.map.dt)  # type: ignore[attr-defined]
            self.poses[tick] = state_from(position, by_type.get("ATTITUDE"))

    def _ready(self, lockstep: bool) -> list[tuple[WorldTruth, VehicleState]]:
        """Truth frames to process now, each with the drone pose to use."""
        if not self.pending or not self.poses:
            return []
        if not lockstep:
            truth = self.pending[-1][0]
            self.pending.clear()
            return [(truth, self.poses.get(truth.tick, self.poses[max(self.poses)]))]
        ready = []
        while self.pending:
            truth, arrived = self.pending[0]
            pose = self.poses.get(truth.tick)
            if pose is None:
                if time.monotonic() - arrived < POSE_WAIT:
                    break
                self.counts["pose_late"] += 1
                pose = self.poses[max(self.poses)]
            ready.append((truth, pose))
            self.pending.pop(0)
        newest = max(self.poses)
        self.poses = {k: v for k, v in self.poses.items() if k >= newest - 50}
        return ready


if __name__ == "__main__":
    raise SystemExit(main())
