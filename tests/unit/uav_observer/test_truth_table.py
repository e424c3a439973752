"""The frame's truth table: the obstacles' values, shared by the frame's readers."""

from __future__ import annotations

import numpy as np

from protocol.messages import ObstacleTruth
from uav_observer.sensor import obstacle_arrays
from uav_observer.truth_table import truth_table


def _frame(shift: float) -> tuple[ObstacleTruth, ...]:
    return tuple(ObstacleTruth(7 - i, i + shift, -i, 0.5 * i, 0.25, 0.3 + 0.1 * i)
                 for i in range(4))


def test_the_table_holds_the_obstacles_values_in_truth_order() -> None:
    frame = _frame(0.5)
    states, radii, ids = truth_table(frame)
    assert ids.tolist() == [7, 6, 5, 4]
    assert states.tolist() == [[o.x, o.y, o.vx, o.vy] for o in frame]
    assert radii.tolist() == [o.radius for o in frame]
    sensed_states, sensed_radii = obstacle_arrays(frame)
    assert sensed_states is states
    assert sensed_radii is radii


def test_a_frame_s_second_reader_gets_the_first_one_s_arrays() -> None:
    frame = _frame(0.0)
    assert truth_table(frame) is truth_table(frame)
    # an equal but new tuple (the next frame's, decoded again) is built anew, and right
    again = _frame(0.0)
    assert truth_table(again) is not truth_table(frame)
    moved_states, _, _ = truth_table(_frame(2.0))
    assert moved_states[:, 0].tolist() == [2.0, 3.0, 4.0, 5.0]


def test_a_list_is_never_taken_for_the_frame_it_was() -> None:
    obstacles = list(_frame(0.0))
    _, _, first_ids = truth_table(obstacles)
    obstacles[0] = ObstacleTruth(1, 9.0, 9.0, 0.0, 0.0, 0.3)
    assert truth_table(obstacles)[2].tolist() == [1, 6, 5, 4]
    assert first_ids.tolist() == [7, 6, 5, 4]


def test_no_obstacle_gives_empty_arrays_of_the_right_shapes() -> None:
    states, radii, ids = truth_table(())
    assert states.shape == (0, 4)
    assert radii.shape == (0,)
    assert ids.dtype == np.int64
    assert ids.shape == (0,)
