"""The metrics' per-pair loop against the array forms, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from uav_observer.metrics import _cutoff_cost, _dense_costs, _distances, _loop_agrees
from uav_observer.metrics_loops import frame_costs, frame_costs_loops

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


def test_the_frame_takes_the_loop_only_where_it_is_compiled_and_agrees() -> None:
    assert _loop_agrees() == COMPILED
    rng = np.random.default_rng(9)
    truth, estimates = rng.normal(0.0, 3.0, (6, 4)), rng.normal(0.0, 3.0, (4, 4))
    for p in (2.0, 1.0):  # any other p takes the array forms
        got = _dense_costs(truth, estimates, 2.0, 2.0, p)
        distance = _distances(truth[:, :2], estimates[:, :2])
        assert got[0].tobytes() == distance.tobytes()
        assert got[2].tobytes() == (np.minimum(distance, 2.0) ** p).tobytes()
