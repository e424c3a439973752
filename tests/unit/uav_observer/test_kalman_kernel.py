"""The tracker's compiled loops (uav_observer/kalman_kernel.py) give what the array forms
give, to the bit (signed zeros included): each stage on random tracks, compiled and as
plain Python (``py_func``), and whole seeded tracker runs with the loops and without."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from protocol.messages import ObstacleTruth, VehicleState
from protocol.scenario import Scenario, SensorConfig, TrackerConfig
from tests.unit.uav_observer.loop_kinds import Kinds, recording
from uav_observer import association, delete, kalman_kernel, predict, update
from uav_observer import tracker as tracker_module
from uav_observer.kalman import Kinematics
from uav_observer.sensor import Detections, sense
from uav_observer.sensors import make_sensor
from uav_observer.tracker import Tracker
from uav_observer.tracks import TrackManagement, TrackSet

numba = pytest.importorskip("numba")
MakeTracks = Callable[[np.random.Generator, int, int], TrackSet]
FIELDS = ("ids", "x", "P", "radius", "hits", "history", "misses", "age", "confirmed", "z")


def _bytes(a: Any) -> tuple[tuple[int, ...], str, bytes]:
    array = np.ascontiguousarray(a)
    return array.shape, array.dtype.str, array.tobytes()


def _forms(compiled: Any) -> list[Callable[..., Any]]:
    """The compiled loop and the same loop run by the Python interpreter."""
    return [compiled, compiled.py_func]


def _array_forms(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every stage takes its array form."""
    for module in (association, delete, predict, tracker_module, update):
        monkeypatch.setattr(module, "compiled", lambda: False)


def test_the_probes_pass_on_this_machine() -> None:
    # numba is installed (the test extra) and this machine's OpenBLAS sums as spelled out
    assert kalman_kernel.compiled()


@pytest.mark.parametrize("kind", ["cv", "ca"])
@pytest.mark.parametrize("n", [2, 3, 17, 130])
def test_predict_and_update_loops_match_numpys_products(
    kind: str, n: int, make_tracks: MakeTracks
) -> None:
    model = Kinematics(kind, position_noise=0.2).motion_model(0.1)  # type: ignore[arg-type]
    rng = np.random.default_rng(n)
    tracks = make_tracks(rng, n, model.dim)
    P = np.array(tracks.P)
    P[0, 0, 1] = P[0, 1, 0] = -0.0  # a signed zero the products must carry as numpy does
    want_x, want_P = predict.predict_arrays(tracks.x, P, model)
    z = tracks.x[:, :2] + rng.normal(size=(n, 2))
    up_x, up_P = update.kalman_update(tracks.x, P, z, model)
    rows = np.arange(n, dtype=np.int64)
    counts = (tracks.hits, tracks.history, tracks.misses, tracks.age)
    for form in _forms(kalman_kernel.predict_kernel):
        x, P_prior = form(tracks.x, P, model.F, model.Q)
        assert _bytes(x) == _bytes(want_x)
        assert _bytes(P_prior) == _bytes(want_P)
    for form in _forms(kalman_kernel.update_kernel):
        x, P_post, *_ = form(tracks.x, P, z, tracks.radius, *counts, tracks.confirmed, rows,
                             z, tracks.radius, model.R, True, 31, 3)
        assert _bytes(x) == _bytes(up_x)
        assert _bytes(P_post) == _bytes(up_P)


@pytest.mark.parametrize("n", [1, 4, 60, 90])
def test_gate_loop_finds_the_array_forms_pairs(n: int, make_tracks: MakeTracks) -> None:
    model = Kinematics().motion_model(0.1)
    rng = np.random.default_rng(20 + n)
    tracks = make_tracks(rng, n, 4)
    detections = Detections.from_points(tracks.x[:, :2] + rng.normal(size=(n, 2)) * 0.5)
    # 60 and 90 tracks: below and above the array form's switch to the band pre-gate
    want = association.gate_pairs(tracks, detections, model, 9.21, loops=False)
    assert want.track_index.size > 0
    for form in _forms(kalman_kernel.gate_kernel):
        ti, dj, d2, det, matching = form(tracks.x, tracks.P, model.R, detections.positions,
                                         9.21)
        assert _bytes(ti) == _bytes(want.track_index)
        assert _bytes(dj) == _bytes(want.detection_index)
        assert _bytes(d2) == _bytes(want.d2)
        assert _bytes(d2 + np.log(det)) == _bytes(want.cost)
        assert matching == association._is_sorted_matching(ti, dj)


def test_update_and_delete_loops_keep_the_books_as_the_array_forms(
    make_tracks: MakeTracks, monkeypatch: pytest.MonkeyPatch
) -> None:
    model = Kinematics().motion_model(0.1)
    management = TrackManagement(confirm_hits=2, confirm_window=4, delete_misses=2,
                                 max_position_variance=1.0)
    rng = np.random.default_rng(9)
    tracks = make_tracks(rng, 12, 4)
    tracks = dataclasses.replace(tracks, history=rng.integers(0, 16, 12),
                                 misses=rng.integers(0, 3, 12), age=rng.integers(1, 6, 12))
    detections = Detections.from_points(rng.normal(size=(5, 2)), radius=0.4)
    pairs = association.Association(np.array([1, 4, 5, 9]), np.array([3, 0, 4, 1]), 12, 5)
    looped = update.update_tracks(tracks, detections, pairs, model, management)
    kept = delete.delete_tracks(looped, management)
    _array_forms(monkeypatch)
    arrays = update.update_tracks(tracks, detections, pairs, model, management)
    for name in FIELDS:
        assert _bytes(getattr(looped, name)) == _bytes(getattr(arrays, name)), name
    want = delete.delete_tracks(arrays, management)
    assert 0 < len(want) < len(arrays)  # some kept, some dropped: the rules were exercised
    assert kept.ids.tolist() == want.ids.tolist()


def _run(scenario: Scenario, count: int, frames: int) -> list[bytes]:
    """Every frame's track set, as bytes, of obstacles crossing a footprint at a corner."""
    tracker = Tracker.from_scenario(scenario)
    rng, sensor = np.random.default_rng([scenario.seed, 1]), make_sensor(scenario.sensor)
    start = np.random.default_rng(scenario.seed).uniform(0.5, 6.0, (count, 2))
    velocity = np.random.default_rng(scenario.seed + 1).uniform(-1.0, 1.0, (count, 2))
    uav = VehicleState(3.0, 3.0, z=-scenario.uav.altitude)
    state, out = tracker.initial_state(), []
    for k in range(frames):
        t = 0.1 * k + (0.05 if k % 9 == 4 else 0.0)  # now and then a late frame
        p = start + velocity * t
        truth = tuple(ObstacleTruth(i, *p[i].tolist(), *velocity[i].tolist(), 0.25)
                      for i in range(count))
        detections, _ = sense(truth, uav, scenario.sensor, rng, 0.25, sensor)
        state = tracker.update(state, detections, t)
        out.append(b"".join(_bytes(getattr(state.tracks, name))[2] for name in FIELDS))
    return out


@pytest.mark.parametrize("model", ["cv", "ca"])
def test_a_seeded_tracker_run_is_the_same_with_the_loops_and_without(
    model: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    scenario = Scenario(seed=3, sensor=SensorConfig(perception="tracker", clutter_rate=2.0,
                                                    position_noise=0.2),
                        tracker=TrackerConfig(model=model,  # type: ignore[arg-type]
                                              mirror_at_border=True))
    assert kalman_kernel.compiled()  # else both runs below take the array forms
    looped = _run(scenario, 25, 80)
    _array_forms(monkeypatch)
    assert looped == _run(scenario, 25, 80)


@pytest.mark.parametrize("model", ["cv", "ca"])
def test_the_packed_frame_gives_the_stages_loops_tracks(
    model: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    scenario = Scenario(seed=4, sensor=SensorConfig(perception="tracker", clutter_rate=3.0,
                                                    position_noise=0.3),
                        tracker=TrackerConfig(model=model,  # type: ignore[arg-type]
                                              mirror_at_border=True, confirm_hits=2))
    tracker = Tracker.from_scenario(scenario)
    first = tracker.update(tracker.initial_state(), Detections.from_points(np.ones((3, 2))), 0.0)
    assert first.tracks.blocks is not None  # the packed frame ran
    packed = _run(scenario, 25, 80)
    # the five stages one by one, each through its own compiled loop
    monkeypatch.setattr(tracker_module, "compiled", lambda: False)
    staged = Tracker.from_scenario(scenario)
    assert staged.update(staged.initial_state(), Detections.from_points(np.ones((3, 2))),
                         0.0).tracks.blocks is None
    assert packed == _run(scenario, 25, 80)


@pytest.mark.parametrize("mirror", [False, True])
def test_the_packed_frame_hands_each_loop_one_kind_of_array(
    mirror: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    # each kind of array a loop is called with is one more loop to load (loop_kinds.py)
    kinds: Kinds = {}
    for name in ("predict_gate_kernel", "update_initiate_kernel"):
        monkeypatch.setattr(tracker_module, name,
                            recording(kinds, name, getattr(tracker_module, name)))
    scenario = Scenario(sensor=SensorConfig(perception="tracker"),
                        tracker=TrackerConfig(mirror_at_border=mirror, confirm_hits=2))
    tracker, rng = Tracker.from_scenario(scenario), np.random.default_rng(5)
    state = tracker.initial_state()
    # no track, one, a few, many, none seen again: every branch of the prediction
    for k, count in enumerate([0, 1, 1, 3, 3, 8, 8, 0, 0, 0, 2, 12, 12]):
        points = rng.uniform(0.0, 20.0, (count, 2))
        state = tracker.update(state, Detections.from_points(points), 0.1 * k)
    # the gate runs in the prediction's loop only when no border reflects the priors
    assert set(kinds) == ({"update_initiate_kernel"} if mirror
                          else {"predict_gate_kernel", "update_initiate_kernel"})
    assert all(len(seen) == 1 for seen in kinds.values()), kinds
