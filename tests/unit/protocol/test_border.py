"""The border's fold: the billiard-ball reflection world_sim, the tracker and the planner share."""

from __future__ import annotations

import numpy as np

from protocol.border import fold


def test_fold_reflects_at_each_side_and_says_where_motion_reversed() -> None:
    p = np.array([0.5, 0.1, 9.9, -0.3, 10.1, 19.6, 5.0])
    folded, flipped = fold(p, 0.25, 9.75)
    # inside; across lo; across hi; further across lo; across hi; a whole round trip on
    # (two reflections, moving the same way again); inside
    np.testing.assert_allclose(folded, [0.5, 0.4, 9.6, 0.8, 9.4, 0.6, 5.0], atol=1e-12)
    assert flipped.tolist() == [False, True, True, True, True, False, False]


def test_fold_broadcasts_per_axis_bounds() -> None:
    p = np.array([[-0.5, 3.0], [2.5, 21.0]])
    folded, flipped = fold(p, np.array([0.0, 1.0]), np.array([2.0, 20.0]))
    np.testing.assert_allclose(folded, [[0.5, 3.0], [1.5, 19.0]], atol=1e-12)
    assert flipped.tolist() == [[True, False], [True, True]]
