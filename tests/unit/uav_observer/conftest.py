"""Shared builders for the uav_observer tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from uav_observer.tracks import TrackSet

MakeTracks = Callable[[np.random.Generator, int, int], TrackSet]


def _random_tracks(rng: np.random.Generator, n: int, dim: int) -> TrackSet:
    """n tracks with random states and random symmetric positive definite covariances."""
    x = rng.normal(size=(n, dim)) * 3.0
    A = rng.normal(size=(n, dim, dim)) * 0.3
    P = A @ A.transpose(0, 2, 1) + np.eye(dim) * 0.01
    ints = np.ones(n, dtype=np.int64)
    return TrackSet(np.arange(n, dtype=np.int64), x, P, np.full(n, 0.25), ints, ints.copy(),
                    np.zeros(n, dtype=np.int64), ints.copy(), np.zeros(n, dtype=np.bool_))


@pytest.fixture
def make_tracks() -> MakeTracks:
    """``make_tracks(rng, n, dim)``: random tracks."""
    return _random_tracks
