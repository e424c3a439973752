"""UAV observer: the helper drone's sensor model and multi-target Kalman tracker.

Pure core, no I/O: :func:`make_observer` gives an :class:`Observer` whose
``update(obstacles, uav, tick, t)`` returns the frame's ``TrackList``. The package
exports what a user of the observer needs; the tracker's five stages (predict,
associate, update, initiate, delete) are imported from their own modules
(``uav_observer.predict``, ``.association``, ``.update``, ``.initiate``, ``.delete``).
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from uav_observer.footprint import Footprint
    from uav_observer.metrics import TrackingMetrics
    from uav_observer.observer import (
        IdealObserver,
        Observer,
        ObserverState,
        TrackerObserver,
        make_observer,
    )
    from uav_observer.sensor import (
        SensorFrame,
        footprint_of,
        sense,
        visible_obstacle_ids,
    )
    from uav_observer.sensors import Sensor, make_sensor
    from uav_observer.tracker import Tracker, TrackerState

_HOME = {"TrackingMetrics": "metrics", "IdealObserver": "observer", "Observer": "observer",
         "ObserverState": "observer", "TrackerObserver": "observer",
         "make_observer": "observer", "Footprint": "footprint", "SensorFrame": "sensor",
         "footprint_of": "sensor", "sense": "sensor", "visible_obstacle_ids": "sensor",
         "Tracker": "tracker", "TrackerState": "tracker", "Sensor": "sensors",
         "make_sensor": "sensors"}
"""Where each export lives: the package loads it (and scipy, filterpy) on first use, so
``uav-observer --help`` does not wait for them."""


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module 'uav_observer' has no attribute {name!r}")
    value = getattr(import_module(f"uav_observer.{_HOME[name]}"), name)
    globals()[name] = value
    return value


__all__ = [
    "Footprint",
    "IdealObserver",
    "Observer",
    "ObserverState",
    "Sensor",
    "SensorFrame",
    "Tracker",
    "TrackerObserver",
    "TrackerState",
    "TrackingMetrics",
    "footprint_of",
    "make_observer",
    "make_sensor",
    "sense",
    "visible_obstacle_ids",
]
