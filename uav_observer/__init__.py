"""UAV observer: the helper drone's sensor model and multi-target Kalman tracker.

Pure core, no I/O: :func:`make_observer` gives an :class:`Observer` whose
``update(obstacles, uav, tick, t)`` returns the frame's ``TrackList``. The package
exports what a user of the observer needs; the tracker's five stages (predict,
associate, update, initiate, delete) are imported from their own modules
(``uav_observer.predict``, ``.association``, ``.update``, ``.initiate``, ``.delete``).
"""

from uav_observer.metrics import TrackingMetrics
from uav_observer.observer import (
    IdealObserver,
    Observer,
    ObserverState,
    TrackerObserver,
    make_observer,
)
from uav_observer.sensor import Footprint, SensorFrame, footprint_of, sense, visible_obstacle_ids
from uav_observer.tracker import Tracker, TrackerState

__all__ = [
    "Footprint",
    "IdealObserver",
    "Observer",
    "ObserverState",
    "SensorFrame",
    "Tracker",
    "TrackerObserver",
    "TrackerState",
    "TrackingMetrics",
    "footprint_of",
    "make_observer",
    "sense",
    "visible_obstacle_ids",
]
