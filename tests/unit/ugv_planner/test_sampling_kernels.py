"""The sampling planner's array kernels give what their dense, one-formula forms give, bit
for bit: the deepest track of the chosen rollout, the intrusion depths computed only for
the (step, disc) pairs a rollout can reach, and the swept first-frame gap."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from protocol.scenario import Scenario
from ugv_planner.sampling import Intrusions, SamplingParams, SamplingPlanner
from ugv_planner.sampling_kernel import disc_depth, disc_depth_arrays
from ugv_planner.velocity_space import Obstacles


def test_deepest_track_sums_the_held_part_and_the_way_on() -> None:
    rng = np.random.default_rng(7)
    head = rng.uniform(0.0, 1.0, (3, 5, 4))  # 3 setpoints held for 5 steps, 4 tracks
    tail = rng.uniform(0.0, 1.0, (6, 10, 4))  # each with 2 ways on
    tail[4, :, 2] += 5.0  # setpoint 2's first way on runs deep into track 2
    intrusions = Intrusions(head, tail, 2)
    reach = np.repeat(head.sum(axis=1), 2, axis=0) + tail.sum(axis=1)
    assert [intrusions.track(r) for r in range(6)] == list(reach.argmax(axis=1))
    assert intrusions.track(4) == 2


def test_deepest_track_without_branches_is_the_held_rollouts() -> None:
    head = np.zeros((2, 3, 3))
    head[1, 2, 1] = 0.4
    head[0, 0, 2] = 0.1
    assert Intrusions(head, None, 1).track(1) == 1
    assert Intrusions(head, None, 1).track(0) == 2


@pytest.mark.parametrize("depth_of", [disc_depth, disc_depth_arrays])
def test_depth_computes_a_late_disc_only_where_the_rollout_reaches_it(depth_of: Any) -> None:
    # the rollout fans out from the origin; a disc that only its last steps reach
    steps = np.arange(1, 16) * 0.2
    angles = np.linspace(0.0, 0.5, 20)
    points = np.exp(1j * angles)[:, None] * steps[None, :]  # (20, 15)
    centres = np.full((15, 2), 2.9 + 0.3j)
    centres[:, 1] = -4.0 - 4.0j  # never reached
    radius = np.full((15, 2), 0.3)
    dense = np.maximum(radius[None] - np.abs(points[:, :, None] - centres[None]), 0.0)
    depth = depth_of(points, centres, radius)
    assert np.array_equal(depth, dense)
    assert depth[:, -1, 0].max() > 0.0
    assert not depth[:, :5, 0].any()
    assert not depth[:, :, 1].any()


def test_first_frame_gap_is_the_swept_closest_distance() -> None:
    planner = SamplingPlanner(Scenario(waypoints=((10.0, 0.0),)), SamplingParams())
    obstacles = Obstacles(np.array([[1.0, 0.5]]), np.array([[0.0, -2.0]]), np.array([0.25]),
                          np.zeros(1), np.zeros(1), np.array([1]))
    robot = np.array([0.0, 0.0])
    ends = np.array([0.2 + 0.0j, 0.0 + 0.0j])  # one step east at 2 m/s, standing still
    gap = planner._first_frame_gap(robot, ends, obstacles)
    step = SamplingParams().step
    for row, end in enumerate(ends):
        s = np.linspace(0.0, 1.0, 100_001)
        ox, oy = 1.0, 0.5 - 2.0 * step * s
        rx, ry = end.real * s, end.imag * s
        assert abs(gap[row, 0] - np.hypot(ox - rx, oy - ry).min()) < 1e-9
