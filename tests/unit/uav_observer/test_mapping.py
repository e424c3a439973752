"""The drone's occupancy grid: the log-odds update, its limits and its quality metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_observer.mapping import GridGeometry, OccupancyBelief, map_quality, observe_cells

GEOMETRY = GridGeometry((0.0, 0.0), 0.5, (20, 20))


def _truth() -> np.ndarray:
    truth = np.zeros(GEOMETRY.shape, bool)
    truth[4:9, 10:14] = True
    return truth


def test_cell_centres_lie_in_their_cells() -> None:
    c = GEOMETRY.centres()
    assert c.shape == (400, 2)
    assert c[0].tolist() == [0.25, 0.25]
    assert c[1].tolist() == [0.25, 0.75]  # row-major: y runs fastest
    assert c[-1].tolist() == [9.75, 9.75]


def test_one_look_adds_the_log_likelihood_ratio_of_its_report() -> None:
    truth, seen = _truth(), np.ones(GEOMETRY.shape, bool)
    rng = np.random.default_rng(3)
    after = observe_cells(OccupancyBelief.unknown(GEOMETRY), seen, truth, 0.9, 0.1, rng)
    u = np.random.default_rng(3).random(GEOMETRY.shape)
    reported = u < np.where(truth, 0.9, 0.1)
    expected = np.where(reported, math.log(9.0), math.log(0.1 / 0.9))
    np.testing.assert_allclose(after.log_odds, expected)
    assert (after.looks == 1).all()


def test_unseen_cells_stay_unknown_and_the_draws_do_not_depend_on_the_footprint() -> None:
    truth = _truth()
    half = np.zeros(GEOMETRY.shape, bool)
    half[:10] = True
    full = np.ones(GEOMETRY.shape, bool)
    a = observe_cells(OccupancyBelief.unknown(GEOMETRY), half, truth, 0.8, 0.05,
                      np.random.default_rng(7))
    b = observe_cells(OccupancyBelief.unknown(GEOMETRY), full, truth, 0.8, 0.05,
                      np.random.default_rng(7))
    assert (a.log_odds[10:] == 0).all()
    assert (a.looks[10:] == 0).all()
    np.testing.assert_array_equal(a.log_odds[:10], b.log_odds[:10])


def test_repeated_looks_converge_on_the_truth_and_stay_clamped() -> None:
    truth, seen = _truth(), np.ones(GEOMETRY.shape, bool)
    rng = np.random.default_rng(11)
    belief = OccupancyBelief.unknown(GEOMETRY)
    for _ in range(30):
        belief = observe_cells(belief, seen, truth, 0.85, 0.1, rng, clamp=5.0)
    assert np.abs(belief.log_odds).max() <= 5.0
    quality = map_quality(belief, truth)
    assert quality.coverage == 1.0
    assert quality.agreement > 0.99


def test_quality_counts_only_the_cells_seen() -> None:
    truth = _truth()
    belief = OccupancyBelief.unknown(GEOMETRY)
    assert map_quality(belief, truth).coverage == 0.0
    assert math.isnan(map_quality(belief, truth).agreement)
    seen = np.zeros(GEOMETRY.shape, bool)
    seen[4:9, 10:14] = True  # only the occupied block
    log_odds = np.where(seen, 1.0, 0.0)
    quality = map_quality(OccupancyBelief(GEOMETRY, log_odds, seen.astype(np.int64)), truth)
    assert quality.coverage == pytest.approx(20 / 400)
    assert quality.agreement == 1.0


@pytest.mark.parametrize(("p_hit", "p_false"), [(0.5, 0.5), (0.1, 0.9), (1.0, 0.1),
                                                 (0.9, 0.0)])
def test_a_detector_no_better_than_chance_is_refused(p_hit: float, p_false: float) -> None:
    with pytest.raises(ValueError, match="p_false"):
        observe_cells(OccupancyBelief.unknown(GEOMETRY), np.ones(GEOMETRY.shape, bool),
                      _truth(), p_hit, p_false, np.random.default_rng(0))
