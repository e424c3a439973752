"""The observer's survey on Zenoh: the true terrain in (to simulate the detector), the
drone's map and density out on ``uav/map`` and ``uav/density``.

The observer reads the true terrain (world_sim's ``world/terrain`` queryable) only to
simulate what its terrain detector reports, exactly as it reads ``world/truth`` to
simulate detections: the :class:`~uav_observer.survey.Surveyor` adds the detector's
misses and false reports. Each frame's map and density go out before the frame's track
list, so a planner that waits for them in lockstep has them as soon as it has the tracks.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from contextlib import ExitStack
from typing import Self, TypeVar

import zenoh

from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.maps import DensityEstimate, OccupancyMap
from protocol.messages import TrackList, VehicleState, WorldTruth
from protocol.scenario import Scenario
from protocol.shell.terrain import fetch_terrain
from uav_observer.survey import Surveyor

__all__ = ["SurveyShell"]

M = TypeVar("M", OccupancyMap, DensityEstimate)


class SurveyShell:
    """The surveyor and its two publishers (a context manager: they close with it)."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, scenario: Scenario,
                 stop: threading.Event) -> None:
        self._session, self._keys = session, keys
        self.surveyor = Surveyor(scenario, fetch_terrain(session, keys, stop))
        self._stack = ExitStack()
        self._map_pub: zenoh.Publisher | None = None
        self._density_pub: zenoh.Publisher | None = None
        self.counts = {"maps": 0, "densities": 0}

    def __enter__(self) -> Self:
        block = zenoh.CongestionControl.BLOCK  # a lockstep planner waits for every beat
        self._map_pub = self._stack.enter_context(self._session.declare_publisher(
            self._keys.uav_map, congestion_control=block))
        self._density_pub = self._stack.enter_context(self._session.declare_publisher(
            self._keys.uav_density, congestion_control=block))
        return self

    def __exit__(self, *exc: object) -> None:
        self._stack.close()

    def frame(self, pose: VehicleState | None, tracks: TrackList, truth: WorldTruth) -> None:
        """One world frame: the surveyor's step with the pose the tracker used (None: none
        had arrived), and whatever it publishes, stamped."""
        assert self._map_pub is not None
        assert self._density_pub is not None
        out = self.surveyor.update(pose, tracks, truth.tick, truth.t)
        now = time.time_ns()
        if out.map is not None:
            self._map_pub.put(encode(_stamped(out.map, now)))
            self.counts["maps"] += 1
        if out.density is not None:
            self._density_pub.put(encode(_stamped(out.density, now)))
            self.counts["densities"] += 1


def _stamped(msg: M, stamp_ns: int) -> M:
    return dataclasses.replace(msg, stamp_ns=stamp_ns)
