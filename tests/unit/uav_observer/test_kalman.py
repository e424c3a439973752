"""Model matrices and the filterpy reference filter (including the 2.0.0 shape bug)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise

from protocol.scenario import load_scenario, with_overrides
from uav_observer.kalman import MIN_POSITION_NOISE, Kinematics, reference_filter, reference_update
from uav_observer.tracker import Tracker

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"


def test_cv_matrices_in_x_y_vx_vy_order() -> None:
    model = Kinematics("cv", max_acceleration=2.0, position_noise=0.05).motion_model(0.1)
    expected_F = np.array([[1, 0, 0.1, 0], [0, 1, 0, 0.1], [0, 0, 1, 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(model.F, expected_F)
    np.testing.assert_allclose(model.H, [[1, 0, 0, 0], [0, 1, 0, 0]])
    np.testing.assert_allclose(model.R, np.eye(2) * 0.05**2)
    # white-noise acceleration, sigma_a = A: Q_pos = dt^4/4 A^2, Q_vel = dt^2 A^2
    assert model.Q[0, 0] == pytest.approx(0.1**4 / 4 * 4.0)
    assert model.Q[2, 2] == pytest.approx(0.1**2 * 4.0)
    assert model.Q[0, 2] == pytest.approx(0.1**3 / 2 * 4.0)
    assert model.Q[0, 1] == 0.0


def test_ca_matrices() -> None:
    model = Kinematics("ca", max_acceleration=2.0).motion_model(0.1)
    assert model.F.shape == (6, 6)
    assert model.F[0, 4] == pytest.approx(0.005)   # x += dt^2/2 ax
    assert model.F[2, 4] == pytest.approx(0.1)     # vx += dt ax
    expected_Q = Q_discrete_white_noise(dim=3, dt=0.1, var=(2.0 * 0.1) ** 2, block_size=2,
                                        order_by_dim=False)
    np.testing.assert_allclose(model.Q, expected_Q)


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_tracker_process_noise_scales_the_acceleration_limit(kind: str) -> None:
    """tracker.process_noise = 0.5 with A = 2 builds the model of A = 1, from the scenario."""
    base = with_overrides(load_scenario(PAPER), {"tracker.model": kind})
    half = Tracker.from_scenario(with_overrides(base, {"tracker.process_noise": 0.5}))
    one = Kinematics(kind, max_acceleration=1.0)  # type: ignore[arg-type]
    np.testing.assert_array_equal(half.kinematics.motion_model(0.1).Q, one.motion_model(0.1).Q)
    default = Tracker.from_scenario(base).kinematics.motion_model(0.1).Q
    assert default[2, 2] == pytest.approx(4.0 * half.kinematics.motion_model(0.1).Q[2, 2])


def test_measurement_noise_is_floored() -> None:
    assert Kinematics(position_noise=0.0).measurement_variance == MIN_POSITION_NOISE**2
    model = Kinematics(position_noise=0.0).motion_model(0.1)
    assert np.linalg.det(model.R) > 0


def test_zero_step_is_the_identity() -> None:
    model = Kinematics().motion_model(0.0)
    np.testing.assert_array_equal(model.F, np.eye(4))
    np.testing.assert_array_equal(model.Q, np.zeros((4, 4)))


@pytest.mark.parametrize("kind", ["cv", "ca"])
def test_reference_filter_keeps_x_a_column_after_updates(kind: str) -> None:
    """filterpy 2.0.0 turns x into (dim_x, dim_z) on update(z_1d, H=H) (docs/stack-notes.md F1)."""
    kin = Kinematics(kind)  # type: ignore[arg-type]
    model = kin.motion_model(0.1)
    kf = reference_filter(model, np.zeros(kin.dim), np.eye(kin.dim))
    rng = np.random.default_rng(0)
    for _ in range(5):
        kf.predict()
        reference_update(kf, rng.normal(size=2), model)  # a 1-D z goes in
        assert kf.x.shape == (kin.dim, 1)
        assert kf.P.shape == (kin.dim, kin.dim)
