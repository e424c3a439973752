"""Track-to-track fusion: a hand-worked two-sensor case, filterpy as the reference."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from protocol.messages import Track, TrackList
from uav_observer.fusion import ONBOARD_ID_BASE, TrackFusion, fuse_pair, predict_track
from uav_observer.kalman import Kinematics

# negligible process noise, so the hand-worked numbers below need no Q
STILL = Kinematics("cv", max_acceleration=2.0, process_noise=1e-9)


def _track(track_id: int, x: float, vx: float, pos_var: float, vel_var: float) -> Track:
    cov = np.diag([pos_var, pos_var, vel_var, vel_var]).reshape(16)
    return Track(track_id, x, 0.0, vx, 0.0, tuple(cov.tolist()), 0.25)


def _fused(drone_age: float, drone_var: float) -> Track:
    """Onboard: x = 1.9 m at t = 1 s, variance 0.01 m²; drone: x = 2.0 - 2 m/s x age,
    moving at 2 m/s, reported ``drone_age`` s before t, position variance ``drone_var``."""
    t = 1.0
    onboard = TrackList(tick=10, t=t, stamp_ns=0, tracks=(_track(3, 1.9, 2.0, 0.01, 0.04),),
                        source_t=t)
    drone = TrackList(tick=10, t=t, stamp_ns=0,
                      tracks=(_track(7, 2.0 - 2.0 * drone_age, 2.0, drone_var, 0.0),),
                      source_t=t - drone_age)
    fused = TrackFusion(STILL).fuse(drone, onboard, 10, t)
    assert len(fused.tracks) == 1, fused.tracks
    return fused.tracks[0]


@pytest.mark.parametrize(("drone_var", "expected"), [
    # x = x_o + P_o / (P_o + P_d) (x_d - x_o) = 1.9 + 0.01 / 0.04 x 0.1
    (0.03, 1.925),
    # 1.9 + 0.01 / 1.0 x 0.1
    (0.99, 1.901),
])
def test_the_drone_track_enters_with_its_age_and_its_covariance(drone_var: float,
                                                                 expected: float) -> None:
    """Predicted over its age (0.3 s at 2 m/s: from 1.4 m to 2.0 m) and weighted by its
    own covariance. Ignoring the age gives 1.775 m (0.03) / 1.895 m (0.99); ignoring the
    covariance gives the same number for both rows."""
    track = _fused(drone_age=0.3, drone_var=drone_var)
    assert track.x == pytest.approx(expected, abs=1e-6)
    assert track.id == 7  # a fused pair keeps the drone's id
    # the fused position variance: P_o P_d / (P_o + P_d)
    assert track.covariance[0] == pytest.approx(0.01 * drone_var / (0.01 + drone_var),
                                                abs=1e-6)
    # the drone's exact velocity (variance 0) wins outright
    assert track.vx == pytest.approx(2.0, abs=1e-6)


def test_fuse_pair_is_the_kalman_update_by_a_state_measurement() -> None:
    """filterpy: prior (x_o, P_o), z = x_d with H = I and R = P_d."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        A, B = rng.normal(size=(2, 4, 4)) * 0.4
        P_o, P_d = A @ A.T + np.eye(4) * 0.05, B @ B.T + np.eye(4) * 0.05
        x_o, x_d = rng.normal(size=(2, 4))
        kf = KalmanFilter(dim_x=4, dim_z=4)
        kf.x, kf.P, kf.H, kf.R = x_o.reshape(4, 1), P_o.copy(), np.eye(4), P_d.copy()
        kf.update(x_d.reshape(4, 1))
        x, P = fuse_pair(x_o, P_o, x_d, P_d)
        np.testing.assert_allclose(x, kf.x.ravel(), atol=1e-5)
        np.testing.assert_allclose(P, kf.P, atol=1e-5)


def test_prediction_grows_the_covariance_with_the_age() -> None:
    kin = Kinematics("cv", max_acceleration=2.0)
    x0, P0 = np.array([0.0, 0.0, 1.0, -1.0]), np.eye(4) * 0.01
    x, P = predict_track(x0, P0, 0.5, kin)
    np.testing.assert_allclose(x, [0.5, -0.5, 1.0, -1.0])
    assert P[0, 0] > 0.01 + 0.25 * 0.01  # F P Fᵀ alone, plus the white acceleration


def test_unmatched_tracks_pass_through_and_onboard_ids_are_offset() -> None:
    onboard = TrackList(tick=5, t=0.5, stamp_ns=0,
                        tracks=(_track(2, 9.0, 0.0, 0.01, 0.01),), source_t=0.5)
    drone = TrackList(tick=5, t=0.5, stamp_ns=0,
                      tracks=(_track(2, 1.0, 1.0, 0.01, 0.01),), source_t=0.3)
    fused = TrackFusion(STILL).fuse(drone, onboard, 5, 0.5)
    by_id = {k.id: k for k in fused.tracks}
    assert set(by_id) == {2, ONBOARD_ID_BASE + 2}
    assert by_id[2].x == pytest.approx(1.2)  # predicted over its 0.2 s age
    assert by_id[ONBOARD_ID_BASE + 2].x == pytest.approx(9.0)
    assert fused.source_t == 0.5
    assert not fused.blind


def test_blind_only_while_neither_source_has_seen_a_frame() -> None:
    empty = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), source_t=0.0, blind=True)
    seen = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), source_t=0.0)
    fusion = TrackFusion(STILL)
    assert fusion.fuse(None, empty, 0, 0.0).blind
    assert fusion.fuse(empty, empty, 0, 0.0).blind
    assert not fusion.fuse(seen, empty, 0, 0.0).blind
    assert not fusion.fuse(empty, seen, 0, 0.0).blind
    assert fusion.fuse(seen, seen, 0, 0.0).tracks == ()
