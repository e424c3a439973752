"""The frame's truth table: the obstacles' values, shared by the frame's readers."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from protocol.messages import ObstacleTruth, Track, VehicleState
from protocol.scenario import SensorConfig
from tests.unit.uav_observer.loop_kinds import Kinds, recording
from uav_observer import TrackingMetrics
from uav_observer import metrics as metrics_module
from uav_observer import sensor as sensor_module
from uav_observer.sensor import obstacle_arrays, sense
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


@pytest.mark.parametrize("count", [0, 1, 4])
def test_a_reader_cannot_write_into_the_shared_arrays(count: int) -> None:
    # the frame's other readers (the sensor model, the metrics, onboard, lidar) would see it
    for array in truth_table(_frame(0.0)[:count]):
        with pytest.raises(ValueError, match="read-only"):
            array[...] = 0


def test_each_loop_the_truth_reaches_sees_its_arrays_read_only_or_not_always_alike(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # each kind of array a loop is called with is one more loop to load (loop_kinds.py);
    # the probes that check the loops at start count too. (A one-row table's view is also
    # contiguous, another layout to numba: not what this pins.)
    kinds: Kinds = {}

    def recorded(module: Any, getter: str) -> None:
        make = getattr(module, getter)

        def get() -> tuple[Callable[..., Any], bool]:
            loop, compiled = make()
            return recording(kinds, getter, loop, layout=False), compiled
        monkeypatch.setattr(module, getter, get)

    recorded(sensor_module, "disc_detections")
    for getter in ("frame_costs", "pair_errors", "disc_contains"):
        recorded(metrics_module, getter)
    assert sensor_module._loop_agrees.__wrapped__()
    assert metrics_module._loop_agrees.__wrapped__()
    monkeypatch.setattr(sensor_module, "_loop_agrees", lambda: True)
    monkeypatch.setattr(metrics_module, "_loop_agrees", lambda: True)
    config, rng, metrics = SensorConfig(sensing_radius=6.0), np.random.default_rng(3), \
        TrackingMetrics()
    for count in (1, 4, 1, 0, 4):
        frame = _frame(float(count))[:count]
        _, footprint = sense(frame, VehicleState(2.0, 0.0, -10.0), config, rng, 0.3)
        tracks = tuple(Track(o.id, o.x + 0.1, o.y, o.vx, o.vy, (0.0,) * 16, o.radius)
                       for o in frame)
        metrics.add_in_view(frame, tracks, footprint)
    assert set(kinds) == {"disc_detections", "frame_costs", "pair_errors", "disc_contains"}
    assert all(len(seen) == 1 for seen in kinds.values()), kinds
