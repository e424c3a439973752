"""The lockstep wait for a beat's map and density is a pure wait: only the observer's
departure ends it, never the wall clock."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.maps import DensityEstimate, OccupancyMap, pack_cells
from protocol.scenario import Scenario
from protocol.shell.session import Inbox, Received
from ugv_planner.shell.drone_map import SurveyFeed

KEYS = RunKeys("unit")


def _feed() -> SurveyFeed:
    session: Any = None  # not used until the feed is entered
    return SurveyFeed(session, KEYS, Scenario(), logging.getLogger("test"), Inbox(8))


def test_a_beat_waits_for_its_map_however_long_while_the_observer_lives() -> None:
    feed = _feed()
    assert feed.ready(5, observer_alive=True)  # not a beat (dt 0.1 s, a beat each 1 s)
    for _ in range(1000):  # no clock in it: the answer does not change by waiting
        assert not feed.ready(10, observer_alive=True)
    assert feed.counts["survey_late"] == 0


def test_a_beat_is_planned_once_its_map_and_density_came_or_the_observer_left() -> None:
    feed = _feed()
    cells = pack_cells(np.zeros((4, 4), bool))
    m = OccupancyMap(10, 1.0, 0, 1, 0.25, (0.0, 0.0), (4, 4), cells, cells)
    d = DensityEstimate(10, 1.0, 0, 0.01, 0.001, 10)
    feed.inbox.put(Received(KEYS.uav_map, encode(m), 0, ""))
    assert not feed.ready(10, observer_alive=True)  # the density is still missing
    feed.inbox.put(Received(KEYS.uav_density, encode(d), 0, ""))
    assert feed.ready(10, observer_alive=True)
    assert not feed.ready(20, observer_alive=True)
    assert feed.ready(20, observer_alive=False)  # gone: plan without, counted
    assert feed.counts["survey_late"] == 1
