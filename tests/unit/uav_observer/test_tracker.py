"""The tracker end to end: convergence, consistency (NEES), ids, clutter, deletion, stubs."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from scipy.stats import chi2

from protocol.scenario import Scenario, SensorConfig, TrackerConfig
from uav_observer.association import Association
from uav_observer.initiate import OnePointInitiator
from uav_observer.kalman import Kinematics, MotionModel, reference_filter, reference_update
from uav_observer.predict import predict_tracks
from uav_observer.sensor import Detections
from uav_observer.tracker import Tracker, TrackerState
from uav_observer.tracks import TrackManagement, TrackSet
from uav_observer.update import update_tracks

DT = 0.1


def tracker_for(**sensor: Any) -> Tracker:
    return Tracker.from_scenario(Scenario(sensor=SensorConfig(perception="tracker", **sensor)))


def run(tracker: Tracker, frames: list[np.ndarray]) -> list[TrackerState]:
    state, states = tracker.initial_state(), []
    for k, points in enumerate(frames):
        state = tracker.update(state, Detections.from_points(points), k * DT)
        states.append(state)
    return states


def cv_truth(starts: np.ndarray, velocities: np.ndarray, frames: int) -> np.ndarray:
    """Truth (frames, n, 4) of constant-velocity targets."""
    t = np.arange(frames)[:, None, None] * DT
    positions = starts[None] + t * velocities[None]
    return np.concatenate((positions, np.broadcast_to(velocities, positions.shape)), axis=2)


def nearest(tracks: TrackSet, point: np.ndarray) -> int:
    return int(np.argmin(np.linalg.norm(tracks.x[:, :2] - point, axis=1)))


def test_zero_noise_tracks_converge_to_the_truth() -> None:
    starts = np.array([[1.0, 1.0], [5.0, 2.0], [3.0, 7.0]])
    velocities = np.array([[1.0, 0.5], [-0.8, 1.2], [0.0, -1.5]])
    truth = cv_truth(starts, velocities, 30)
    states = run(tracker_for(position_noise=0.0), [frame[:, :2] for frame in truth])
    final = states[-1].tracks
    assert len(final) == 3
    assert final.confirmed.all()
    for target in truth[-1]:
        i = nearest(final, target[:2])
        np.testing.assert_allclose(final.x[i, :2], target[:2], atol=1e-6)
        np.testing.assert_allclose(final.x[i, 2:], target[2:], atol=1e-4)
    assert sorted(final.ids.tolist()) == [1, 2, 3]


def test_ca_model_follows_a_constant_acceleration_target() -> None:
    tracker = dataclasses.replace(tracker_for(position_noise=0.0),
                                  kinematics=Kinematics("ca", 2.0, 0.0))
    t = np.arange(40) * DT
    frames = [np.array([[1.0 + 0.5 * ti + 0.5 * ti**2, 2.0 - 0.25 * ti**2]]) for ti in t]
    final = run(tracker, frames)[-1].tracks
    assert final.dim == 6
    np.testing.assert_allclose(final.x[0, :2], frames[-1][0], atol=1e-6)
    np.testing.assert_allclose(final.x[0, 2:4], [0.5 + t[-1], -0.5 * t[-1]], atol=1e-3)
    np.testing.assert_allclose(final.x[0, 4:], [1.0, -0.5], atol=1e-2)


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_tracker_agrees_with_per_track_filterpy_filters(kind: str) -> None:
    """The vectorised path and one filterpy KalmanFilter per track, on the same frames."""
    kinematics = Kinematics(kind, 2.0, 0.05)  # type: ignore[arg-type]
    tracker = dataclasses.replace(tracker_for(), kinematics=kinematics)
    rng = np.random.default_rng(30)
    truth = cv_truth(np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 6.0]]),
                     np.array([[1.0, 0.0], [0.0, 1.0], [1.0, -1.0]]), 25)
    frames = [frame[:, :2] + rng.normal(0, 0.05, (3, 2)) for frame in truth]
    final = run(tracker, frames)[-1].tracks
    model = kinematics.motion_model(DT)
    P0 = OnePointInitiator(2.0, 2.0).prior_covariance(model)
    for j in range(3):
        x0 = np.zeros(kinematics.dim)
        x0[:2] = frames[0][j]
        kf = reference_filter(model, x0, P0)
        for points in frames[1:]:
            kf.predict()
            reference_update(kf, points[j], model)
        i = int(np.flatnonzero(final.ids == j + 1)[0])
        np.testing.assert_allclose(final.x[i], kf.x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(final.P[i], kf.P, rtol=0, atol=1e-9)


class InOrder:
    """A stub associator: detection i belongs to track i."""

    def __call__(self, tracks: TrackSet, detections: Detections,
                 model: MotionModel) -> Association:
        index = np.arange(min(len(tracks), len(detections)), dtype=np.int64)
        return Association(index, index, len(tracks), len(detections))


def nees_per_frame(sigma_a: float, max_acceleration: float, seed: int) -> np.ndarray:
    """NEES (runs * targets, frames) of the CV tracker on targets that really are CV.

    ``sigma_a`` is the truth's white acceleration (0: exactly constant velocity);
    initial velocities are drawn from the tracker's own prior, so it is consistent from
    the first frame.
    """
    noise, runs, frames, side = 0.05, 25, 40, 5
    # detection j is target j's: the stub leaves the filter alone, with no gate misses
    tracker = dataclasses.replace(
        tracker_for(position_noise=noise),
        kinematics=Kinematics("cv", max_acceleration, noise), associator=InOrder())
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) * 20.0
    n = len(grid)
    errors = np.zeros((runs, n, frames))
    for r in range(runs):
        state = np.concatenate((grid, rng.normal(0, 2.0 / np.sqrt(2), (n, 2))), axis=1)
        tracker_state = tracker.initial_state()
        for k in range(frames):
            if k:
                a = rng.normal(0, sigma_a, (n, 2))
                state = state + np.concatenate((state[:, 2:] * DT + a * DT**2 / 2, a * DT), 1)
            z = state[:, :2] + rng.normal(0, noise, (n, 2))
            tracker_state = tracker.update(tracker_state, Detections.from_points(z), k * DT)
            tracks = tracker_state.tracks
            assert tracks.ids.tolist() == list(range(1, n + 1))
            e = tracks.x - state
            # NEES = e^T P^-1 e per target
            weighted = np.linalg.solve(tracks.P, e[:, :, None])[:, :, 0]
            errors[r, :, k] = np.einsum("ni,ni->n", e, weighted)
    return errors.reshape(runs * n, frames)


@pytest.mark.parametrize(("sigma_a", "max_acceleration"), [
    (0.0, 1e-3),   # constant-velocity targets, a CV model with (almost) no process noise
    (2.0, 2.0),    # targets driven by the white acceleration the model assumes (A = 2)
])
def test_nees_is_consistent_for_the_cv_model(sigma_a: float, max_acceleration: float) -> None:
    nees = nees_per_frame(sigma_a, max_acceleration, seed=31)
    samples = nees.shape[0]
    # independent targets and runs at one frame: mean NEES ~ chi2(4 N) / N
    low, high = chi2.ppf([0.025, 0.975], 4 * samples) / samples
    per_frame = nees.mean(axis=0)
    inside = (per_frame >= low) & (per_frame <= high)
    assert inside.mean() >= 0.85
    assert low <= per_frame[5:].mean() <= high


def test_nees_shows_an_inconsistent_filter() -> None:
    """The check can fail: a CV model with A = 2 on exactly CV targets is pessimistic."""
    nees = nees_per_frame(0.0, 2.0, seed=32)
    low = chi2.ppf(0.025, 4 * nees.shape[0]) / nees.shape[0]
    assert nees[:, 10:].mean() < low


def test_two_crossing_targets_keep_their_ids() -> None:
    # paths cross at (5, 5); the bodies pass 0.5 m apart in time, as two 0.25 m discs can
    starts = np.array([[2.0, 2.0], [2.0, 8.0]])
    velocities = np.array([[1.0, 1.0], [1.0, -1.0]])
    truth = cv_truth(starts, velocities, 61)
    truth[:, 1, :2] += np.array([0.25, 0.25])   # B a quarter of a second later
    rng = np.random.default_rng(33)
    frames = [frame[:, :2] + rng.normal(0, 0.05, (2, 2)) for frame in truth]
    states = run(tracker_for(), frames)
    owner: dict[int, set[int]] = {}
    for k, state in enumerate(states[2:], start=2):
        assert len(state.tracks) == 2
        for j in range(2):
            owner.setdefault(j, set()).add(
                int(state.tracks.ids[nearest(state.tracks, truth[k, j, :2])]))
    assert owner == {0: {1}, 1: {2}}


def test_clutter_alone_confirms_no_track() -> None:
    tracker = tracker_for(clutter_rate=2.0)
    rng = np.random.default_rng(34)
    state, tentative = tracker.initial_state(), 0
    for k in range(200):
        n = rng.poisson(2.0)
        points = rng.uniform(-8.0, 8.0, (n, 2))
        state = tracker.update(state, Detections.from_points(points), k * DT)
        assert not state.tracks.confirmed.any()
        tentative = max(tentative, len(state.tracks))
    assert tentative > 0
    assert state.next_id > 300   # every clutter point started a track, none survived


def test_a_target_that_stops_being_detected_is_deleted_after_k_misses() -> None:
    tracker = dataclasses.replace(tracker_for(), management=dataclasses.replace(
        tracker_for().management, delete_misses=4))
    frames = [np.array([[1.0 + 0.1 * k, 1.0]]) for k in range(10)] + [np.empty((0, 2))] * 6
    counts = [len(s.tracks) for s in run(tracker, frames)]
    # last hit on frame 9; misses on 10..13; gone on the 4th miss
    assert counts == [1] * 13 + [0] * 3


def test_ids_are_never_reused() -> None:
    tracker = tracker_for()
    frames = ([np.array([[0.0, 0.0]])] * 5 + [np.empty((0, 2))] * 4
              + [np.array([[0.0, 0.0]])] * 5)
    states = run(tracker, frames)
    assert states[4].tracks.ids.tolist() == [1]
    assert len(states[8].tracks) == 0
    assert states[-1].tracks.ids.tolist() == [2]


class NeverAssociate:
    """A stub associator: every detection is left to the initiator."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, tracks: TrackSet, detections: Detections,
                 model: MotionModel) -> Association:
        self.calls += 1
        empty = np.empty(0, dtype=np.int64)
        return Association(empty, empty, len(tracks), len(detections))


def test_stub_associator_leaves_every_detection_to_the_initiator() -> None:
    stub = NeverAssociate()
    tracker = dataclasses.replace(tracker_for(), associator=stub)
    frames = [np.array([[0.0, 0.0], [3.0, 3.0]])] * 6
    states = run(tracker, frames)
    assert stub.calls == 6
    assert states[-1].next_id == 13
    assert not any(s.tracks.confirmed.any() for s in states)
    # with 0 hits after birth a tentative 3-of-5 track is hopeless after 3 misses
    assert len(states[-1].tracks) == 6


def test_tracker_config_drives_the_stages() -> None:
    scenario = Scenario(tracker=TrackerConfig(model="ca", gate_probability=0.9, confirm_hits=2,
                                              confirm_window=4, delete_misses=5))
    tracker = Tracker.from_scenario(scenario)
    assert tracker.kinematics.dim == 6
    assert tracker.management.confirm_hits == 2
    assert tracker.management.delete_misses == 5
    assert tracker.associator.gate == pytest.approx(chi2.ppf(0.9, 2))  # type: ignore[attr-defined]


@pytest.mark.parametrize("mirror", [False, True])
def test_a_track_follows_a_bounce_only_when_it_mirrors_at_the_border(mirror: bool) -> None:
    # a target at 2 m/s reflected off the left side (x = r = 0.25), as world_sim moves it
    scenario = Scenario(sensor=SensorConfig(perception="tracker", position_noise=0.01),
                        tracker=TrackerConfig(mirror_at_border=mirror))
    tracker = Tracker.from_scenario(scenario)
    assert tracker.bounds == ((scenario.map.width, scenario.map.height) if mirror else None)
    free = 1.25 - 2.0 * DT * np.arange(14)  # reaches the line at frame 5
    x = np.where(free < 0.25, 0.5 - free, free)
    frames = [np.array([[xi, 5.0]]) for xi in x]
    last = run(tracker, frames)[-1].tracks
    confirmed = last.select(last.confirmed)
    if mirror:
        # one track all along, already moving away from the wall
        assert len(confirmed) == 1
        assert int(confirmed.ids[0]) == 1
        assert confirmed.x[0, 2] > 1.0
    else:
        # the unmirrored track predicts on through the wall, misses the bounced detections
        # and is deleted; a new track takes over
        assert 1 not in confirmed.ids.tolist()
        assert len(confirmed) == 1


def batched_vs_filterpy_gap(kind: str, ours: Any, seed: int = 40) -> float:
    """Largest relative difference of states and covariances between the batched stages (with
    ``ours(model)`` in place of each frame's model) and one filterpy KalmanFilter per
    track, over 300 frames of random spacing, random misses and random measurements."""
    kinematics = Kinematics(kind, 2.0, 0.1)  # type: ignore[arg-type]
    rng = np.random.default_rng(seed)
    n, management = 8, TrackManagement(delete_misses=10**6)
    first = kinematics.motion_model(DT)
    x0 = np.zeros((n, kinematics.dim))
    x0[:, :2] = rng.uniform(0.0, 20.0, (n, 2))
    P0 = OnePointInitiator(2.0, 2.0).prior_covariance(first)
    ones = np.ones(n, dtype=np.int64)
    tracks = TrackSet(np.arange(n, dtype=np.int64), x0, np.repeat(P0[None], n, axis=0),
                      np.full(n, 0.25), ones, ones, np.zeros(n, dtype=np.int64), ones,
                      np.zeros(n, dtype=np.bool_))
    filters = [reference_filter(first, x0[i], P0) for i in range(n)]
    gap = 0.0
    for _ in range(300):
        dt = float(rng.choice([DT, DT, 0.05, 0.2]))
        model = kinematics.motion_model(dt)
        tracks = predict_tracks(tracks, ours(model))
        rows = np.flatnonzero(rng.random(n) < 0.8)
        z = tracks.x[:, :2] + rng.normal(0.0, 0.3, (n, 2))
        detections = Detections.from_points(z[rows])
        assigned = Association(rows, np.arange(rows.size, dtype=np.int64), n, rows.size)
        tracks = update_tracks(tracks, detections, assigned, ours(model), management)
        for i, kf in enumerate(filters):
            kf.F, kf.Q = model.F, model.Q
            kf.predict()
            if i in rows:
                reference_update(kf, z[i], model)
            gap = max(gap, _relative_gap(tracks.x[i], kf.x[:, 0]),
                      _relative_gap(tracks.P[i], kf.P))
    return gap


def _relative_gap(ours: np.ndarray, reference: np.ndarray) -> float:
    return float((np.abs(ours - reference) / (1.0 + np.abs(reference))).max())


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_batched_filter_is_filterpys_over_a_long_random_sequence(kind: str) -> None:
    """The hot path is batched (all tracks in one call per step); filterpy, one object per
    track, is the reference: they agree to rounding over 300 frames (filterpy inverts S by
    LAPACK, the batch by cofactors: a few 1e-12 apart, relative, for the CA model)."""
    assert batched_vs_filterpy_gap(kind, lambda model: model) < 1e-11


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_the_filterpy_comparison_sees_a_missing_process_or_measurement_noise(kind: str) -> None:
    def no_q(model: MotionModel) -> MotionModel:
        return MotionModel(model.dt, model.F, np.zeros_like(model.Q), model.H, model.R)

    def tenth_r(model: MotionModel) -> MotionModel:
        return MotionModel(model.dt, model.F, model.Q, model.H, model.R / 10.0)

    assert batched_vs_filterpy_gap(kind, no_q) > 1e-3
    assert batched_vs_filterpy_gap(kind, tenth_r) > 1e-3
