"""The tracks' acceleration as the sampling planner fits it (ugv_planner/track_motion.py)."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.scenario import Scenario, with_overrides
from ugv_planner.sampling import SamplingParams, SamplingPlanner
from ugv_planner.track_motion import AccelerationEstimator
from ugv_planner.velocity_space import Obstacles

IDS = np.array([4])


def _feed(estimator: AccelerationEstimator, velocities: list[tuple[float, float]],
          sigma: float = 0.0, dt: float = 0.1) -> np.ndarray:
    out = np.zeros((1, 2))
    for k, v in enumerate(velocities):
        out = estimator.update(IDS, k * dt, np.array([v]), np.array([sigma]))
    return out


def test_constant_acceleration_is_recovered_exactly() -> None:
    a = (1.2, -0.5)
    velocities = [(0.3 + a[0] * 0.1 * k, 0.8 + a[1] * 0.1 * k) for k in range(6)]
    assert _feed(AccelerationEstimator(2.0), velocities)[0] == pytest.approx(a)


def test_a_bounce_mirrors_the_history_instead_of_a_spike() -> None:
    # vx grows at +1 m/s² and flips sign at a wall after frame 3: the mirrored motion
    # decelerates at -1 m/s² in x, and y is untouched
    velocities = [(1.0 + 0.1 * k, 0.5) for k in range(4)] + [(-(1.0 + 0.1 * k), 0.5)
                                                              for k in range(4, 6)]
    assert _feed(AccelerationEstimator(2.0), velocities)[0] == pytest.approx((-1.0, 0.0))


def test_noisy_velocities_are_trusted_less_and_clipped_to_the_limit() -> None:
    velocities = [(0.1 * 3.0 * k, 0.0) for k in range(5)]  # 3 m/s²: above the 2 m/s² limit
    exact = _feed(AccelerationEstimator(2.0), velocities)[0]
    noisy = _feed(AccelerationEstimator(2.0), velocities, sigma=0.5)[0]
    assert np.hypot(*exact) == pytest.approx(2.0)
    assert 0.0 < noisy[0] < exact[0]


def test_a_frame_seen_twice_is_stored_once_and_gone_tracks_are_forgotten() -> None:
    estimator = AccelerationEstimator(2.0)
    _feed(estimator, [(0.0, 0.0), (0.1, 0.0)])
    again = estimator.update(IDS, 0.1, np.array([[5.0, 0.0]]), np.zeros(1))
    assert again[0] == pytest.approx((1.0, 0.0))
    estimator.update(np.array([9]), 0.2, np.zeros((1, 2)), np.zeros(1))
    assert estimator.update(IDS, 0.3, np.array([[0.3, 0.0]]), np.zeros(1))[0] == \
        pytest.approx((0.0, 0.0))


def test_prediction_follows_the_segment_and_holds_the_speed_limit() -> None:
    scenario = with_overrides(Scenario(), {"planner.name": "sampling"})
    planner = SamplingPlanner(scenario, SamplingParams(accel_horizon=10.0))
    obstacles = Obstacles(np.array([[5.0, 5.0]]), np.array([[0.5, 0.0]]), np.array([0.25]),
                          np.zeros(1), np.zeros(1), IDS)
    free = planner._predict(obstacles, np.array([[1.0, 0.0]]), 0.0)[:, 0, :]
    tau = np.arange(1, free.shape[0] + 1) * 0.1
    # below the limit (2 m/s until τ = 1.5 s): p0 + v τ + a τ² / 2, as world_sim moves it
    assert free[:, 0] == pytest.approx(5.0 + 0.5 * tau + 0.5 * tau ** 2)
    fast = planner._predict(obstacles, np.array([[2.0, 0.0]]), 0.0)[:, 0, :]
    assert np.all(np.diff(fast[:, 0]) <= scenario.obstacles.max_speed * 0.1 + 1e-9)
