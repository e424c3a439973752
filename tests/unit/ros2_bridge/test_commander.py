"""/cmd_vel to a NED setpoint: body axes, the yaw rate's turn, rejection and hold."""

import math

import pytest

from protocol.messages import VehicleState
from ros2_bridge.commander import CMD_VEL_HOLD, CmdVel, CmdVelGate, map_velocity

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
