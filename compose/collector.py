"""The launcher's own seat in the run: it watches truth, events and plans as they pass.

It collects the episode (for plots and equivalence checks) and renders the once-per-second
status line. Like every other process it only enqueues in callbacks.
"""

from __future__ import annotations

import json
import math
from types import TracebackType
from typing import Any

import zenoh

from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.messages import PlanState, TrackList, WorldEvent, WorldTruth
from protocol.session import Inbox

__all__ = ["Collector"]


class Collector:
    """A Zenoh session that records world truth, events, tracks and plans of one run."""

    def __init__(self, keys: RunKeys, endpoint: str, waypoints: tuple[tuple[float, float], ...],
                 client: bool = False) -> None:
        self.keys, self.waypoints = keys, waypoints
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"' if client else '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints", "[]" if client else '["tcp/127.0.0.1:0"]')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("transport/link/tx/lease", "1000")
        self._conf = conf
        self.inbox = Inbox()
        self.truths: list[WorldTruth] = []
        self.events: list[WorldEvent] = []
        self.plans: list[PlanState] = []
        self.tracks: list[TrackList] = []
        self.drops = 0

    def __enter__(self) -> Collector:
        self.session = zenoh.open(self._conf)
        k = self.keys
        self._subs = [self.session.declare_subscriber(key, self.inbox.callback)
                      for key in (k.world_truth, k.world_events, k.ugv_plan, k.uav_tracks)]
        self._token = self.session.liveliness().declare_token(k.alive("launcher"))
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._token.undeclare()  # type: ignore[no-untyped-call]
        for sub in self._subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
        self.session.close()  # type: ignore[no-untyped-call]

    def pump(self, timeout: float) -> None:
        first = self.inbox.get(timeout)
        kinds: dict[str, tuple[type[Any], list[Any]]] = {
            self.keys.world_truth: (WorldTruth, self.truths),
            self.keys.world_events: (WorldEvent, self.events),
            self.keys.ugv_plan: (PlanState, self.plans),
            self.keys.uav_tracks: (TrackList, self.tracks)}
        for item in ([first] if first else []) + self.inbox.drain():
            cls, into = kinds[item.key]
            try:
                into.append(decode(item.payload, cls))
            except ProtocolError:
                self.drops += 1

    def status_line(self) -> str:
        if not self.truths:
            return "waiting for the first frame..."
        truth = self.truths[-1]
        plan = self.plans[-1] if self.plans else None
        ugv = (truth.ugv.x, truth.ugv.y)
        nearest = min((math.dist(ugv, (o.x, o.y)) - o.radius for o in truth.obstacles),
                      default=math.inf)
        goal = math.dist(ugv, self.waypoints[min(truth.waypoint_index, len(self.waypoints) - 1)])
        return (f"tick {truth.tick:5d} t={truth.t:6.1f}s case {plan.case if plan else '-':>2} "
                f"nearest obstacle {nearest:5.2f} m  waypoint {truth.waypoint_index} "
                f"at {goal:5.2f} m  tracks {len(self.tracks[-1].tracks) if self.tracks else 0}")
