"""Collision: the bodies touch at the closest approach within a frame (Sec. II-A)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from world_sim import closest_approach, separation
from world_sim.collision import as_complex

R = 0.25


def approach(robot0: complex, robot1: complex, obs0: list[complex],
             obs1: list[complex]) -> np.ndarray:
    return closest_approach(robot0, robot1, np.array(obs0), np.array(obs1))


def test_touching_and_not_touching_at_rest() -> None:
    d = approach(0j, 0j, [0.49 + 0j, 0.51j, 3 + 4j], [0.49 + 0j, 0.51j, 3 + 4j])
    np.testing.assert_allclose(d, [0.49, 0.51, 5.0])
    assert (separation(d, R, R) < 0).tolist() == [True, False, False]
    np.testing.assert_allclose(separation(d, R, R), [-0.01, 0.01, 4.5])


def test_pass_through_between_frames_is_caught() -> None:
    # at both frame instants the centres are 1 m apart, but the obstacle crosses the robot
    d = approach(0j, 0j, [-1 + 0j, -1 + 0.6j], [1 + 0j, 1 + 0.6j])
    np.testing.assert_allclose(d, [0.0, 0.6], atol=1e-15)
    assert (separation(d, R, R) < 0).tolist() == [True, False]


def test_both_moving_head_on() -> None:
    d = approach(-1 + 0j, 1 + 0j, [1 + 0.3j], [-1 + 0.3j])
    np.testing.assert_allclose(d, [0.3])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=8, max_size=8))
def test_matches_dense_sampling_of_the_linear_motion(c: list[float]) -> None:
    a, b = complex(c[0], c[1]), complex(c[2], c[3])
    o0, o1 = complex(c[4], c[5]), complex(c[6], c[7])
    s = np.linspace(0.0, 1.0, 2001)
    dense = np.abs((o0 + s * (o1 - o0)) - (a + s * (b - a))).min()
    d = approach(a, b, [o0], [o1])[0]
    assert d <= dense + 1e-12
    assert d >= dense - 0.01  # the grid's own error


def test_as_complex() -> None:
    np.testing.assert_array_equal(as_complex([[1.0, 2.0], [3.0, -4.0]]), [1 + 2j, 3 - 4j])
