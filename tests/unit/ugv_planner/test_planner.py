"""Planner objects: intermediate-target holding, waypoints, the baseline, the factory."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import pytest

from protocol.messages import (
    PlanState,
    Track,
    TrackList,
    TrackStatus,
    VehicleState,
    VelocityCommand,
)
from protocol.scenario import Scenario
from ugv_planner import PaperPlanner, StraightPlanner, make_planner
from ugv_planner.geometry import intermediate_targets
from ugv_planner.paper_params import PaperParams

TARGET = (10.0, -0.5)  # the conftest's default waypoint: region II is x >= 0, y <= 0
DT = 0.1
Feed = Callable[..., tuple[VelocityCommand, PlanState]]
MoverFactory = Callable[..., Any]


@pytest.fixture
def obstacle(mover: MoverFactory) -> Any:
    """Static, on the path, 0.15 m left of it."""
    return mover(3, (2.0, 0.05))


def _planner(waypoints: list[tuple[float, float]] | None = None,
             hold_targets: bool = False) -> PaperPlanner:
    config = PaperParams(safe_zone_distance=0.25, hold_targets=hold_targets)
    return PaperPlanner(config, waypoints or [TARGET], 0.2)


def _frame(planner: PaperPlanner | StraightPlanner, tick: int, robot: tuple[float, float],
           movers: list[Any]) -> tuple[VelocityCommand, PlanState]:
    tracks = TrackList(tick, tick * DT, 0, tuple(m.at(0.0) for m in movers))
    return planner.plan(tracks, VehicleState(*robot), tick, tick * DT)


def test_intermediate_target_is_chosen_afresh_each_frame_by_default(
        feed: Feed, obstacle: Any) -> None:
    planner = _planner()
    _, first = feed(planner, [obstacle])
    assert first.case == 3
    moved = (0.3, -0.2)
    fresh = min(intermediate_targets(moved, TARGET, obstacle.final, 0.5),
                key=lambda p: math.dist(moved, p) + math.dist(p, TARGET))
    assert math.dist(fresh, first.intermediate_target) > 1e-3
    _, state = _frame(planner, 4, moved, [obstacle])
    assert state.case == 3
    assert state.intermediate_target == pytest.approx(fresh)


def test_intermediate_target_is_held_until_reached(feed: Feed, obstacle: Any) -> None:
    planner = _planner(hold_targets=True)
    _, first = feed(planner, [obstacle])
    assert first.case == 3
    held = first.intermediate_target
    # from a robot pushed off its line the fresh detour would differ, but it is held
    moved = (0.3, -0.2)
    fresh = min(intermediate_targets(moved, TARGET, obstacle.final, 0.5),
                key=lambda p: math.dist(moved, p) + math.dist(p, TARGET))
    assert math.dist(fresh, held) > 1e-3
    command, state = _frame(planner, 4, moved, [obstacle])
    assert state.case == 3
    assert state.intermediate_target == held
    heading = (held[0] - moved[0], held[1] - moved[1])
    assert command.vx * heading[1] - command.vy * heading[0] == pytest.approx(0.0, abs=1e-9)
    # reached (within planner.target_tolerance): let go, head for the waypoint again
    _, state = _frame(planner, 5, (held[0] + 0.1, held[1]), [obstacle])
    assert state.intermediate_target != held
    assert state.case == 1


def test_intermediate_target_released_when_path_clears(feed: Feed, obstacle: Any) -> None:
    planner = _planner(hold_targets=True)
    _, first = feed(planner, [obstacle])
    assert first.intermediate_target != ()
    command, state = _frame(planner, 4, (0.05, 0.0), [])
    assert state.case == 1
    assert state.intermediate_target == ()
    assert state.most_critical_obstacle == -1
    direction = (TARGET[0] - 0.05, TARGET[1])
    assert command.vx * direction[1] - command.vy * direction[0] == pytest.approx(0.0, abs=1e-9)


def test_new_most_critical_obstacle_replaces_held_target(feed: Feed, obstacle: Any,
                                                         mover: MoverFactory) -> None:
    planner = _planner(hold_targets=True)
    _, first = feed(planner, [obstacle])
    held = first.intermediate_target
    nearer = mover(9, (1.0, 0.02))
    states = [_frame(planner, 4 + k, (0.0, 0.0), [obstacle, nearer])[1] for k in range(4)]
    # the newcomer needs four observations before it can be the most critical obstacle
    assert [s.most_critical_obstacle for s in states] == [3, 3, 3, 9]
    assert [s.intermediate_target == held for s in states] == [True, True, True, False]
    assert math.dist(states[-1].intermediate_target, nearer.final) >= 0.5 - 1e-9


def test_waypoints_are_sequenced_and_goal_stops() -> None:
    planner = _planner([(1.0, 0.0), (5.0, 0.0)])
    command, state = _frame(planner, 0, (0.0, 0.0), [])
    assert state.waypoint_index == 0
    command, state = _frame(planner, 1, (0.9, 0.0), [])
    assert state.waypoint_index == 1
    assert (command.vx, command.vy) == pytest.approx((2.0, 0.0))
    command, state = _frame(planner, 2, (4.9, 0.05), [])
    assert state.waypoint_index == 1
    assert (command.vx, command.vy) == (0.0, 0.0)
    assert (state.vx, state.vy) == (0.0, 0.0)


def test_tentative_tracks_are_ignored(feed: Feed, obstacle: Any) -> None:
    tentative = dataclasses.replace(obstacle, status=TrackStatus.TENTATIVE)
    _, state = feed(_planner(), [tentative])
    assert state.case == 1


def test_plan_state_fields(feed: Feed, obstacle: Any) -> None:
    command, state = feed(_planner(), [obstacle], first_tick=10)
    assert (command.tick, state.tick, state.stamp_ns) == (13, 13, 0)
    assert command.t == state.t == pytest.approx(1.3)
    assert (state.vx, state.vy) == (command.vx, command.vy)
    assert math.hypot(command.vx, command.vy) == pytest.approx(2.0)


def _episode(planner: PaperPlanner) -> list[object]:
    outputs: list[object] = []
    x = y = 0.0
    for tick in range(60):
        t = tick * DT
        tracks = TrackList(tick, t, 0, tuple(
            Track(i, 1.0 + 2.0 * i - 0.3 * t * i, 3.0 - 0.8 * t + 0.1 * i, -0.3 * i, -0.8,
                  (0.0,) * 16, 0.25) for i in range(5)))
        command, state = planner.plan(tracks, VehicleState(x, y), tick, t)
        outputs.append((command, state))
        x, y = x + command.vx * DT, y + command.vy * DT
    return outputs


def test_deterministic_bit_for_bit() -> None:
    first = _episode(PaperPlanner(PaperParams(), [(10.0, 10.0)], 0.2))
    second = _episode(PaperPlanner(PaperParams(), [(10.0, 10.0)], 0.2))
    assert first == second
    assert {s.case for _, s in first} - {1} != set()  # it did have to react


def test_straight_planner_ignores_obstacles(mover: MoverFactory) -> None:
    planner = StraightPlanner(2.0, [(3.0, 4.0)], 0.2)
    command, state = _frame(planner, 0, (0.0, 0.0), [mover(1, (0.6, 0.8))])
    assert (command.vx, command.vy) == pytest.approx((1.2, 1.6))
    assert (state.case, state.most_critical_obstacle, state.intermediate_target) == (0, -1, ())
    command, state = _frame(planner, 1, (3.0, 3.9), [])
    assert (command.vx, command.vy) == (0.0, 0.0)


def test_make_planner_chooses_by_name() -> None:
    scenario = Scenario()
    assert isinstance(make_planner(scenario), PaperPlanner)
    straight = dataclasses.replace(
        scenario, planner=dataclasses.replace(scenario.planner, name="straight"))
    assert isinstance(make_planner(straight), StraightPlanner)


def test_observations_are_stamped_with_the_sensor_frame_not_the_publication() -> None:
    """A 5 Hz sensor republishes each list on the next 10 Hz frame: the memory must not
    store the repeat as a new observation (a staircase for the cubic extrapolation)."""
    planner = PaperPlanner(PaperParams(), [TARGET], 0.2)
    for tick in range(8):
        source = tick - tick % 2  # sensor frames on even ticks, repeated on odd ones
        x = 2.0 - 0.05 * source
        track = Track(7, x, 0.8, -0.5, 0.0, (0.0,) * 16, 0.25)
        planner.plan(TrackList(tick, tick * DT, 0, (track,), source_tick=source,
                               source_t=source * DT),
                     VehicleState(0.0, 0.0), tick, tick * DT)
    history = planner.state.memory[7]
    assert [round(o.t, 9) for o in history] == [0.0, 0.2, 0.4, 0.6]
    assert [o.x for o in history] == pytest.approx([2.0, 1.9, 1.8, 1.7])
    fresh = PaperPlanner(PaperParams(), [TARGET], 0.2)  # no source_t: the list is fresh
    fresh.plan(TrackList(3, 0.3, 0, (Track(7, 2.0, 0.8, 0, 0, (0.0,) * 16, 0.25),)),
               VehicleState(0.0, 0.0), 3, 0.3)
    assert fresh.state.memory[7][-1].t == 0.3


def test_latency_compensation_predicts_tracks_to_now() -> None:
    """Tracks from 0.3 s ago enter the memory moved by v * 0.3 s and stamped now; off
    (the paper), they enter as they are, stamped with their sensor frame."""
    track = Track(4, 2.0, 0.5, -1.0, 0.5, (0.0,) * 16, 0.25)
    late = TrackList(10, 1.0, 0, (track,), source_tick=7, source_t=7 * DT)
    on = PaperPlanner(PaperParams(latency_compensation=True), [TARGET], 0.2)
    on.plan(late, VehicleState(0.0, 0.0), 10, 1.0)
    seen = on.state.memory[4][-1]
    assert (seen.t, seen.x, seen.y) == pytest.approx((1.0, 1.7, 0.65))
    off = PaperPlanner(PaperParams(), [TARGET], 0.2)
    off.plan(late, VehicleState(0.0, 0.0), 10, 1.0)
    assert (off.state.memory[4][-1].t, off.state.memory[4][-1].x) == pytest.approx((0.7, 2.0))
