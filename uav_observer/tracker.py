"""The multi-target tracker: five stages, each in its own module (Stone-Soup style).

``Tracker.update`` is predict -> gate/associate -> update -> initiate -> delete, on one
sensor frame, returning a new :class:`TrackerState`. The stages it calls for association
and initiation are fields, so tests can hand it stubs.

The hot path is batched: every stage works on all tracks at once, states (n, d) and
covariances (n, d, d) stacked in a :class:`~uav_observer.tracks.TrackSet`, so a frame
costs a fixed number of numpy calls whatever the number of tracks, where one filterpy
``KalmanFilter`` per track would cost a chain of Python calls per track. filterpy stays
the reference: the models are built with it (:mod:`kalman`) and the tests run one
``KalmanFilter`` per track beside the batch and compare states and covariances. At the
sizes of a frame (tens of tracks) numpy's per-call cost dominates, so the stages avoid
calls rather than flops: ``H x`` and ``H P H^T`` are slices (H = [I 0] picks them out
exactly), a track without a detection is updated with the rest and then left as it was,
and gated pairs that share no track and no detection are taken as the assignment without
the solver. Each product that rounds (``F P F^T``, ``K``, the Joseph form) is the same
numpy call on the same operands as before, so the tracks are the same to the last bit.
Where numba is installed the stages run as compiled loops that sum each product in
OpenBLAS's own order (:mod:`kalman_kernel`), one call per stage, the same tracks again.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from protocol.scenario import Scenario
from uav_observer.association import (
    LOOP_LIMIT,
    Association,
    Associator,
    GatedPairs,
    GlobalNearestNeighbour,
    assign_gated,
)
from uav_observer.delete import TRACE_MARGIN, delete_tracks
from uav_observer.initiate import Initiator, OnePointInitiator
from uav_observer.kalman import FloatArray, Kinematics, MotionModel
from uav_observer.kalman_kernel import (
    compiled,
    predict_gate_kernel,
    predict_packed_kernel,
    update_initiate_kernel,
)
from uav_observer.predict import predict_tracks, reflect
from uav_observer.sensor import Detections
from uav_observer.tracks import TrackManagement, TrackSet, set_writeable
from uav_observer.update import update_tracks

__all__ = ["Tracker", "TrackerState"]

_SAME_DT = 1e-12
"""Two frame spacings (s) this close share one motion model."""


@dataclass(frozen=True, slots=True, eq=False)
class TrackerState:
    """Everything the tracker carries from one sensor frame to the next."""

    tracks: TrackSet
    next_id: int = 1
    """Id the next new track gets: ids are never reused."""
    t: float | None = None
    """Time (s) of the last sensor frame, None before the first."""
    model: MotionModel | None = None
    """The last step's motion model, reused while the frame spacing stays the same."""
    prior: FloatArray | None = None
    """The initiator's prior covariance under ``model``, when the packed frame made it."""


@dataclass(frozen=True, slots=True)
class Tracker:
    """Kalman multi-target tracker with global nearest neighbour association."""

    kinematics: Kinematics = field(default_factory=Kinematics)
    management: TrackManagement = field(default_factory=TrackManagement)
    associator: Associator = field(
        default_factory=lambda: GlobalNearestNeighbour.from_probability(0.99)
    )
    initiator: Initiator = field(default_factory=OnePointInitiator)
    bounds: tuple[float, float] | None = None
    """Map (width, height) (m) to reflect predictions in (``tracker.mirror_at_border``)."""

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Tracker:
        """The tracker the scenario's sensor, tracker and obstacle settings describe.

        The stages' compiled loops are loaded (compiled on an empty cache) and probed here,
        once per process, so a process that builds its tracker before it reports ready
        does not pay for them on its first sensor frame."""
        if compiled():
            _load_frame_loops()
        o, tracker = scenario.obstacles, scenario.tracker
        return cls(
            kinematics=Kinematics(tracker.model, o.max_acceleration,
                                  scenario.sensor.position_noise, tracker.process_noise),
            management=TrackManagement.from_config(tracker),
            associator=GlobalNearestNeighbour.from_probability(tracker.gate_probability),
            initiator=OnePointInitiator(o.max_speed, o.max_acceleration, tracker.confirm_hits),
            bounds=((scenario.map.width, scenario.map.height) if tracker.mirror_at_border
                    else None),
        )

    def initial_state(self) -> TrackerState:
        """No tracks yet."""
        return TrackerState(TrackSet.empty(self.kinematics.dim))

    def motion_model(self, state: TrackerState, t: float) -> MotionModel:
        """The model from the last frame's time to ``t`` (s)."""
        dt = 0.0 if state.t is None else t - state.t
        if state.model is not None and abs(state.model.dt - dt) < _SAME_DT:
            return state.model
        return self.kinematics.motion_model(dt)

    def update(self, state: TrackerState, detections: Detections, t: float) -> TrackerState:
        """One sensor frame at time ``t`` (s): the five stages."""
        model = self.motion_model(state, t)
        if (model.measures_position and type(self.initiator) is OnePointInitiator
                and compiled()):
            return self._update_packed(state, detections, t, model)
        predicted = predict_tracks(state.tracks, model, self.bounds)
        association = self.associator(predicted, detections, model)
        updated = update_tracks(predicted, detections, association, model, self.management)
        next_id = state.next_id
        unused = association.unassigned_detections()
        if unused.size:  # no detection left, no track to initiate
            initiated = self.initiator(detections.select(unused), model, next_id)
            updated, next_id = updated.concat(initiated), next_id + len(initiated)
        kept = delete_tracks(updated, self.management)
        return TrackerState(kept, next_id, t, model)

    def _update_packed(self, state: TrackerState, detections: Detections, t: float,
                       model: MotionModel) -> TrackerState:
        """:meth:`update` on packed tracks (:meth:`TrackSet.from_packed`): predict in one
        compiled call, the associator as ever, then update, initiate and the deletion rules
        in one more; the same tracks as the five stages one by one."""
        tracks, d = state.tracks, model.dim
        floats, ints = tracks.packed()
        floats, association = self._predict_associate(tracks, floats, detections, model)
        rules, prior = self.management, state.prior
        if prior is None or model is not state.model:
            prior = cast(OnePointInitiator, self.initiator).prior_covariance(model)
        floats, ints, confirmed, doomed, reached = update_initiate_kernel(
            floats, ints, tracks.confirmed, association.track_index,
            association.detection_index, detections.positions, detections.radii, prior,
            model.R_diagonal is not None, rules.confirm_window, rules.confirm_hits,
            rules.delete_misses, rules.max_position_variance * TRACE_MARGIN, state.next_id)
        kept = TrackSet.from_packed(d, floats, ints, confirmed)
        if reached:  # a trace near the bound: the eigenvalue rule decides (delete.py)
            doomed |= kept.position_variance() > rules.max_position_variance
            if doomed.any():
                kept = kept.select(~doomed)
        # a new track for each detection no track took
        next_id = state.next_id + len(detections) - association.detection_index.size
        return TrackerState(kept, next_id, t, model, prior)

    def _predict_associate(self, tracks: TrackSet, floats: FloatArray,
                           detections: Detections, model: MotionModel
                           ) -> tuple[FloatArray, Association]:
        """The priors' floats block and the association: the default associator's gate
        in the same compiled call as the prediction when no border reflects the priors
        and one row of numpy's does not differ (one track), else the associator called
        on the predicted set."""
        n, gnn = len(tracks), self.associator
        if (type(gnn) is GlobalNearestNeighbour and self.bounds is None and n >= 2
                and n * len(detections) <= LOOP_LIMIT):
            floats, ti, dj, d2, det, matching = predict_gate_kernel(
                floats, model.F, model.Q, model.R, detections.positions, gnn.gate)
            pairs = GatedPairs(ti, dj, d2, d2 + np.log(det), matching)
            # read-only, as every other path hands the update its block (with_floats):
            # the compiled update is loaded for one kind of block, not two
            set_writeable(floats, False)
            return floats, assign_gated(pairs, n, len(detections))
        if n:
            floats = self._predict_packed(tracks, floats, model)
        return floats, self.associator(tracks.with_floats(floats), detections, model)

    def _predict_packed(self, tracks: TrackSet, floats: FloatArray, model: MotionModel
                        ) -> FloatArray:
        """The floats block of the priors (predict.py's ``predict_tracks``)."""
        d = model.dim
        floats = predict_packed_kernel(floats, model.F, model.Q)
        if len(tracks) == 1:  # numpy takes one row times F^T as a vector-matrix product
            floats[:, :d] = np.ascontiguousarray(tracks.x) @ model.F.T
        if self.bounds is not None:
            x, P = floats[:, :d], floats[:, d:d + d * d].reshape(len(tracks), d, d)
            x_in, P_in = x, P
            x, P = reflect(x, P, tracks.radius, self.bounds)
            if x is not x_in or P is not P_in:
                floats = floats.copy()
                floats[:, :d], floats[:, d:d + d * d] = x, P.reshape(len(tracks), d * d)
        return floats


@functools.cache
def _load_frame_loops() -> None:
    """A few made-up frames through the packed frame, once per process: numba loads each
    loop for the argument types a frame passes (read-only blocks, their views) here
    rather than on the first real frame."""
    tracker, rng = Tracker(), np.random.default_rng(0)
    state, points = tracker.initial_state(), rng.uniform(0.0, 10.0, (6, 2))
    for k in range(4):
        moved = points + rng.normal(0.0, 0.1, points.shape)
        state = tracker.update(state, Detections.from_points(moved[: 6 - k % 2]), 0.1 * k)
