"""The planner's inputs from the drone's survey: ``uav/map`` and ``uav/density``.

The observer publishes both on a fixed beat (uav_observer.survey.map_beat). In lockstep
the planner plans a beat's frame only once that frame's map and density are here, so
it sees them at the same frame as the in-process runner does. That is a pure wait, as
for the tracks: no wall-clock bound decides it; it gives up (plans without them, logged
and counted) only when the observer that publishes them is gone (its liveliness token
dropped). In realtime it hands the planner whatever arrived by then. A sample that does
not decode is counted and logged, never fatal.
"""

from __future__ import annotations

import logging
from contextlib import ExitStack
from typing import Any, Self

import zenoh

from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.maps import DensityEstimate, OccupancyMap, map_beat
from protocol.scenario import Scenario
from protocol.shell.session import Inbox, take

__all__ = ["SurveyFeed"]


class SurveyFeed:
    """Subscribers of ``uav/map`` and ``uav/density`` (a context manager)."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, scenario: Scenario,
                 log: logging.Logger, wake: Inbox) -> None:
        self._session, self._keys, self._log = session, keys, log
        self._dt, self._every = scenario.map.dt, scenario.mapping.publish_every
        self.inbox = Inbox(64)
        self.inbox.on_put = wake.nudge  # the planner's loop wakes for a late map
        self._maps: dict[int, OccupancyMap] = {}
        self._densities: dict[int, DensityEstimate] = {}
        self._stack = ExitStack()
        self.counts = {"maps": 0, "densities": 0, "survey_dropped": 0, "survey_late": 0}

    def __enter__(self) -> Self:
        for key in (self._keys.uav_map, self._keys.uav_density):
            self._stack.enter_context(self._session.declare_subscriber(key,
                                                                       self.inbox.callback))
        return self

    def __exit__(self, *exc: object) -> None:
        self._stack.close()

    def pump(self) -> None:
        for item in take(self.inbox, 0.0):
            try:
                if item.key == self._keys.uav_map:
                    m = decode(item.payload, OccupancyMap)
                    self._maps[m.tick] = m
                    self.counts["maps"] += 1
                else:
                    d = decode(item.payload, DensityEstimate)
                    self._densities[d.tick] = d
                    self.counts["densities"] += 1
            except ProtocolError as exc:
                self.counts["survey_dropped"] += 1
                self._log.warning("dropped a sample on %s: %s", item.key, exc)

    def ready(self, tick: int, observer_alive: bool) -> bool:
        """Lockstep: whether frame ``tick`` may be planned: not a beat, or its map and
        density are here, or the observer that would send them is gone."""
        self.pump()
        if not map_beat(tick, self._dt, self._every) or (
                tick in self._maps and tick in self._densities):
            return True
        if observer_alive:
            return False
        self.counts["survey_late"] += 1
        self._log.warning("no drone map/density for tick %d and the observer is gone: "
                          "planning without", tick)
        return True

    def deliver(self, planner: Any, tick: int) -> None:
        """Hand ``planner`` every map and density of frames up to ``tick``, oldest first,
        through its ``see_map`` / ``see_density`` (where it has them)."""
        self.pump()
        for store, method in ((self._maps, "see_map"), (self._densities, "see_density")):
            for k in sorted(k for k in store if k <= tick):
                msg = store.pop(k)
                if hasattr(planner, method):
                    getattr(planner, method)(msg)
