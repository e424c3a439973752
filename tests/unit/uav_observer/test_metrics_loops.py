"""The metrics' per-pair loop against the array forms, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from uav_observer.footprint import Disc
from uav_observer.metrics import (
    _assign_dense,
    _cutoff_cost,
    _dense_costs,
    _distances,
    _loop_agrees,
)
from uav_observer.metrics_loops import (
    disc_contains,
    disc_contains_loops,
    frame_costs,
    frame_costs_loops,
    pair_errors,
    pair_errors_loops,
)

frame_costs_kernel, COMPILED = frame_costs()


def _array_forms(truth: np.ndarray, estimates: np.ndarray, cutoff: float, c: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    distance = _distances(truth[:, :2], estimates[:, :2])
    return distance, _cutoff_cost(distance, cutoff), np.minimum(distance, c) ** 2.0


@pytest.mark.parametrize("loop", [frame_costs_loops, frame_costs_kernel],
                         ids=["python", "compiled"])
@pytest.mark.parametrize("seed", range(4))
def test_the_loop_gives_the_array_forms_bytes(loop: object, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(30):
        n, m = int(rng.integers(1, 14)), int(rng.integers(1, 14))
        scale = float(rng.choice([1e-3, 1.0, 5.0, 1e3]))
        truth = rng.normal(0.0, scale, (n, 4))
        estimates = np.concatenate((truth[rng.integers(0, n, m // 2)]
                                    + rng.normal(0.0, 0.5, (m // 2, 4)),
                                    rng.normal(0.0, scale, (m - m // 2, 4))))
        estimates[0, 1] = np.nan if seed == 3 else estimates[0, 1]
        got = loop(truth, estimates, 2.0, 2.0)  # type: ignore[operator]
        for a, b in zip(got, _array_forms(truth, estimates, 2.0, 2.0), strict=True):
            assert a.shape == b.shape
            assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("loop", [pair_errors_loops, pair_errors()[0]],
                         ids=["python", "compiled"])
@pytest.mark.parametrize("seed", range(4))
def test_the_pairs_and_their_squared_error_sums_are_numpys(loop: object, seed: int) -> None:
    rng = np.random.default_rng([seed, 2])
    for size in [*range(1, 14), 20, 33, 50] * 3:  # up to 100 squares: below and past 8
        n, m = size, int(rng.integers(size, size + 3))
        scale = float(rng.choice([1e-6, 1.0, 1e6]))
        truth = rng.normal(0.0, scale, (n, 4))
        estimates = truth[rng.integers(0, n, m)] + rng.normal(0.0, 0.5, (m, 4))
        estimates[0, 0] = np.nan if seed == 3 else estimates[0, 0]
        distance, cost, _ = _array_forms(truth, estimates, 2.0, 2.0)
        pairs = _assign_dense(distance, cost, 2.0)
        error = truth[pairs.truth_index] - estimates[pairs.track_index]
        want = (pairs.truth_index, pairs.track_index,
                np.array([(error[:, :2] ** 2).sum(), (error[:, 2:] ** 2).sum()]))
        got = loop(truth, estimates, *linear_sum_assignment(cost), distance, 2.0)  # type: ignore[operator]
        for a, b in zip(got, want, strict=True):
            assert a.shape == b.shape
            assert a.dtype == b.dtype
            assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("loop", [disc_contains_loops, disc_contains()[0]],
                         ids=["python", "compiled"])
def test_the_disc_loop_holds_the_points_the_disc_holds(loop: object) -> None:
    rng = np.random.default_rng(5)
    points = rng.normal(0.0, 3.0, (400, 4))
    points[:50, :2] = [1.0, -2.0] + 2.5 * np.column_stack(  # on the rim, or a hair off
        (np.cos(np.arange(50.0)), np.sin(np.arange(50.0))))
    disc = Disc(1.0, -2.0, 2.5)
    got = loop(points, disc.x, disc.y, disc.radius**2)  # type: ignore[operator]
    assert got.tobytes() == disc.contains(points[:, :2]).tobytes()


def test_the_frame_takes_the_loop_only_where_it_is_compiled_and_agrees() -> None:
    assert _loop_agrees() == COMPILED
    rng = np.random.default_rng(9)
    truth, estimates = rng.normal(0.0, 3.0, (6, 4)), rng.normal(0.0, 3.0, (4, 4))
    for p in (2.0, 1.0):  # any other p takes the array forms
        got = _dense_costs(truth, estimates, 2.0, 2.0, p)
        distance = _distances(truth[:, :2], estimates[:, :2])
        assert got[0].tobytes() == distance.tobytes()
        assert got[2].tobytes() == (np.minimum(distance, 2.0) ** p).tobytes()
