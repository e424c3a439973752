"""/cmd_vel to a NED setpoint: body axes, the yaw rate's turn, rejection and hold."""

import math

import pytest

from protocol.messages import VehicleState
from ros2_bridge.commander import CMD_VEL_HOLD, SCHEDULE_MAX, CmdVel, CmdVelGate, map_velocity

NORTH = VehicleState(0.0, 0.0, yaw=0.0)
EAST = VehicleState(0.0, 0.0, yaw=math.pi / 2)


def test_forward_follows_the_heading_and_left_is_to_port() -> None:
    assert map_velocity(CmdVel(1.0, 0.0, 0.0), NORTH, 0.1) == pytest.approx((1.0, 0.0))
    assert map_velocity(CmdVel(1.0, 0.0, 0.0), EAST, 0.1) == pytest.approx((0.0, 1.0))
    # left of a rover heading north is west: NED y negative
    assert map_velocity(CmdVel(0.0, 1.0, 0.0), NORTH, 0.1) == pytest.approx((0.0, -1.0))


def test_a_counter_clockwise_yaw_rate_turns_the_velocity_by_w_dt() -> None:
    vx, vy = map_velocity(CmdVel(1.0, 0.0, 1.0), NORTH, 0.1)
    # ROS's counter-clockwise (to the west) is NED's negative yaw
    assert math.atan2(vy, vx) == pytest.approx(-0.1)
    assert math.hypot(vx, vy) == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [CmdVel(math.nan, 0.0, 0.0), CmdVel(0.0, math.inf, 0.0),
                                 CmdVel(1.0, 0.0, -math.inf)])
def test_a_non_finite_twist_is_rejected_and_the_last_good_one_stays(bad: CmdVel) -> None:
    gate, problem = CmdVelGate().offer(CmdVel(0.5, 0.0, 0.0), 1.0)
    assert problem is None
    after, problem = gate.offer(bad, 1.1)
    assert problem is not None
    assert "not finite" in problem
    assert after is gate
    assert after.setpoint(11, 1.1, NORTH, 0.1).vx == pytest.approx(0.5)


def test_no_twist_or_a_stale_one_commands_a_stop() -> None:
    assert (CmdVelGate().setpoint(3, 0.3, NORTH, 0.1).vx, 0.0) == (0.0, 0.0)
    gate, _ = CmdVelGate().offer(CmdVel(1.0, 0.0, 0.0), 1.0)
    fresh = gate.setpoint(10, 1.0 + CMD_VEL_HOLD, NORTH, 0.1)
    stale = gate.setpoint(11, 1.0 + CMD_VEL_HOLD + 0.1, NORTH, 0.1)
    assert (fresh.tick, fresh.vx) == (10, pytest.approx(1.0))
    assert (stale.tick, stale.vx, stale.vy) == (11, 0.0, 0.0)


def test_a_stamped_twist_waits_for_its_frame_and_then_holds_from_its_stamp() -> None:
    gate, _ = CmdVelGate().offer(CmdVel(1.0, 0.0, 0.0, stamp_ns=2_000_000_000), 0.0)
    gate, _ = gate.offer(CmdVel(0.5, 0.0, 0.0, stamp_ns=1_000_000_000), 0.0)
    assert gate.setpoint(9, 0.9, NORTH, 0.1).vx == 0.0  # neither has started
    assert gate.setpoint(10, 1.0, NORTH, 0.1).vx == pytest.approx(0.5)
    assert gate.setpoint(20, 2.0, NORTH, 0.1).vx == pytest.approx(1.0)
    # 2.0 + hold is the last frame the twist stamped 2.0 commands
    assert gate.setpoint(25, 2.0 + CMD_VEL_HOLD, NORTH, 0.1).vx == pytest.approx(1.0)
    assert gate.setpoint(26, 2.6, NORTH, 0.1).vx == 0.0


def test_pruning_keeps_the_twist_in_force_and_those_still_ahead() -> None:
    gate = CmdVelGate()
    for k in range(5):
        gate, _ = gate.offer(CmdVel(0.1 * k, 0.0, 0.0, stamp_ns=k * 100_000_000), 0.0)
    pruned = gate.pruned(0.25)
    assert [start for start, _, _ in pruned.schedule] == [200_000_000, 300_000_000,
                                                          400_000_000]
    for t in (0.25, 0.3, 0.45):
        assert pruned.setpoint(0, t, NORTH, 0.1) == gate.setpoint(0, t, NORTH, 0.1)


def test_unset_and_wall_clock_stamps_count_from_arrival() -> None:
    wall = 1_700_000_000 * 1_000_000_000
    for stamp in (0, wall):
        gate, _ = CmdVelGate().offer(CmdVel(1.0, 0.0, 0.0, stamp_ns=stamp), 3.0)
        assert gate.setpoint(30, 3.0, NORTH, 0.1).vx == pytest.approx(1.0)
        assert gate.setpoint(36, 3.6, NORTH, 0.1).vx == 0.0


def test_the_later_of_two_twists_with_one_stamp_wins() -> None:
    gate, _ = CmdVelGate().offer(CmdVel(1.0, 0.0, 0.0, stamp_ns=100_000_000), 0.0)
    gate, _ = gate.offer(CmdVel(0.3, 0.0, 0.0, stamp_ns=100_000_000), 0.0)
    assert gate.setpoint(1, 0.1, NORTH, 0.1).vx == pytest.approx(0.3)


def test_twists_replaced_before_any_frame_used_them_are_counted_superseded() -> None:
    gate = CmdVelGate()
    for k in range(3):  # three arrive between frames: two never command one
        gate, _ = gate.offer(CmdVel(0.1 * (k + 1), 0.0, 0.0), 1.0)
    assert gate.setpoint(10, 1.0, NORTH, 0.1).vx == pytest.approx(0.3)
    gate = gate.pruned(1.0)
    gate, _ = gate.offer(CmdVel(0.5, 0.0, 0.0), 1.0)  # replaces a used one
    gate = gate.pruned(1.1)
    assert gate.superseded == 2
    assert len(gate.schedule) == 1


def test_a_flood_of_future_stamps_keeps_the_nearest_and_the_twist_in_force() -> None:
    gate, _ = CmdVelGate().offer(CmdVel(1.0, 0.0, 0.0), 0.0)
    for k in range(SCHEDULE_MAX + 10):
        gate, _ = gate.offer(CmdVel(0.5, 0.0, 0.0, stamp_ns=(k + 1) * 10**9), 0.0)
    assert len(gate.schedule) == SCHEDULE_MAX
    assert gate.superseded == 11  # the farthest 11 made room
    assert gate.setpoint(0, 0.0, NORTH, 0.1).vx == pytest.approx(1.0)
    assert gate.in_force(1.0) is not None


def test_a_script_whose_every_twist_commands_a_frame_supersedes_none() -> None:
    gate = CmdVelGate()
    for k in range(4):
        gate, _ = gate.offer(CmdVel(1.0, 0.0, 0.0, stamp_ns=k * 300_000_000), 0.0)
    for tick in range(12):
        gate = gate.pruned(tick * 0.1)
    assert gate.superseded == 0
