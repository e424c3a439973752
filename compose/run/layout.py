"""Random mission layouts for sweeps: start and goal anywhere, from the trial's seed.

A planner tuned on one corner-to-corner leg could be tuned to it; with ``cosim sweep
--random-layout D`` every trial draws its own start and goal, uniform in the map and at
least D metres apart, from ``default_rng([seed, LAYOUT_STREAM])``, a stream of its own (the
obstacles use ``[seed, 0, i]``, the sensor ``[seed, 1]``). Every cell of a sweep sees the
same layouts, as it sees the same obstacles. The obstacles then start away from the drawn
start and goal (``obstacles.start_clearance``), as they do on the fixed leg.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from protocol.errors import ScenarioError
from protocol.scenario import Scenario

__all__ = ["LAYOUT_STREAM", "random_layout"]

LAYOUT_STREAM = 3
_MAX_DRAWS = 10_000


def random_layout(scenario: Scenario, seed: int, min_distance: float) -> dict[str, Any]:
    """Overrides ``ugv.start`` and ``waypoints`` (one leg) for the trial with ``seed``."""
    w, h = scenario.map.width, scenario.map.height
    if min_distance > math.hypot(w, h):
        raise ScenarioError(f"--random-layout {min_distance}: longer than the map's diagonal "
                            f"({math.hypot(w, h):.1f} m)")
    rng = np.random.default_rng([seed, LAYOUT_STREAM])
    for _ in range(_MAX_DRAWS):
        start, goal = rng.uniform((0.0, 0.0), (w, h), size=(2, 2)).tolist()
        if math.dist(start, goal) >= min_distance:
            return {"ugv.start": start, "waypoints": [goal]}
    raise ScenarioError(f"--random-layout {min_distance}: no start and goal that far apart "
                        f"in {_MAX_DRAWS} draws")
