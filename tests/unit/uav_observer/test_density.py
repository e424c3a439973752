"""The density estimate: a ratio of the window's sums, with a standard error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_observer.density import estimate_density


def test_density_is_the_ratio_of_sums() -> None:
    d = estimate_density([2, 4, 0], [10.0, 20.0, 10.0])
    assert d.value == pytest.approx(6 / 40)
    assert d.frames == 3


def test_the_error_shrinks_with_the_window_and_covers_the_truth() -> None:
    rng = np.random.default_rng(5)
    area, true_density = 80.0, 0.1
    short = [int(c) for c in rng.poisson(true_density * area, 20)]
    long = [int(c) for c in rng.poisson(true_density * area, 2000)]
    a = estimate_density(short, [area] * 20, independent_every=1)
    b = estimate_density(long, [area] * 2000, independent_every=1)
    assert b.error < a.error
    assert abs(b.value - true_density) < 3 * b.error


def test_correlated_frames_count_as_fewer_samples() -> None:
    counts, areas = [3, 5] * 50, [50.0] * 100
    assert (estimate_density(counts, areas, independent_every=10).error
            > estimate_density(counts, areas, independent_every=1).error)


def test_nothing_seen_is_nan_not_zero() -> None:
    d = estimate_density([0, 0], [0.0, 0.0])
    assert math.isnan(d.value)
    with pytest.raises(ValueError, match="counts"):
        estimate_density([1], [1.0, 2.0])


def test_a_footprint_seeing_part_of_the_map_states_the_sampling_error() -> None:
    counts, areas = [3] * 20, [100.0] * 20
    whole = estimate_density(counts, areas, independent_every=1, map_free_area=100.0)
    half = estimate_density(counts, areas, independent_every=1, map_free_area=200.0)
    assert whole.error == 0.0  # every frame the same, and the footprint sees the whole map
    # D (1 - p) / A_view = 0.03 * 0.5 / 100
    assert math.isclose(half.error, math.sqrt(0.03 * 0.5 / 100.0))
    assert half.value == whole.value == 0.03
