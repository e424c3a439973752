"""UAV observer: the helper drone's sensor model and multi-target Kalman tracker.

Pure core, no I/O: :func:`make_observer` gives an :class:`Observer` whose
``update(obstacles, uav, tick, t)`` returns the frame's ``TrackList``.
"""

from uav_observer.association import (
    Association,
    Associator,
    GatedPairs,
    GlobalNearestNeighbour,
    assign_gated,
    gate_pairs,
)
from uav_observer.delete import delete_tracks
from uav_observer.initiate import Initiator, OnePointInitiator
from uav_observer.kalman import (
    MIN_POSITION_NOISE,
    Kinematics,
    MotionModel,
    reference_filter,
    reference_update,
)
from uav_observer.metrics import FrameAssignment, TrackingMetrics, assign_tracks, gospa
from uav_observer.observer import (
    IdealObserver,
    Observer,
    ObserverState,
    TrackerObserver,
    advance,
    make_observer,
    to_protocol_tracks,
)
from uav_observer.predict import predict_tracks
from uav_observer.sensor import (
    Detections,
    Footprint,
    SensorFrame,
    footprint_of,
    obstacle_arrays,
    sense,
    sensor_fires,
    visible_obstacle_ids,
)
from uav_observer.tracker import Tracker, TrackerState
from uav_observer.tracks import TrackManagement, TrackSet
from uav_observer.update import kalman_update, update_tracks

__all__ = [
    "MIN_POSITION_NOISE",
    "Association",
    "Associator",
    "Detections",
    "Footprint",
    "FrameAssignment",
    "GatedPairs",
    "GlobalNearestNeighbour",
    "IdealObserver",
    "Initiator",
    "Kinematics",
    "MotionModel",
    "Observer",
    "ObserverState",
    "OnePointInitiator",
    "SensorFrame",
    "TrackManagement",
    "TrackSet",
    "Tracker",
    "TrackerObserver",
    "TrackerState",
    "TrackingMetrics",
    "advance",
    "assign_gated",
    "assign_tracks",
    "delete_tracks",
    "footprint_of",
    "gate_pairs",
    "gospa",
    "kalman_update",
    "make_observer",
    "obstacle_arrays",
    "predict_tracks",
    "reference_filter",
    "reference_update",
    "sense",
    "sensor_fires",
    "to_protocol_tracks",
    "update_tracks",
    "visible_obstacle_ids",
]
