"""The UGV autopilot: the kinematic and rover models, setpoint-loss failsafe, arming, map."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.messages import VelocityCommand
from protocol.scenario import MapConfig, Scenario, UgvConfig
from world_sim import UgvBody, World, arm_ugv, failsafe_active, initial_ugv, ugv_step
from world_sim.ugv import limit_turn

CFG = UgvConfig(start=(50.0, 50.0), model="rover", max_speed=2.0, max_acceleration=2.0,
                max_yaw_rate=1000.0, setpoint_timeout=1.0)
"""The rover with a turn limit too wide to bind: only the acceleration limit acts."""
KINEMATIC = UgvConfig(start=(50.0, 50.0), model="kinematic", max_speed=2.0,
                      setpoint_timeout=1.0)
TURNING = UgvConfig(start=(50.0, 50.0), model="rover", max_speed=2.0, max_acceleration=2.0,
                    max_yaw_rate=1.0, setpoint_timeout=1.0)
BIG = MapConfig(width=100.0, height=100.0, dt=0.1)


def cmd(tick: int, vx: float, vy: float) -> VelocityCommand:
    return VelocityCommand(tick=tick, t=tick * 0.1, vx=vx, vy=vy)


@settings(max_examples=40, deadline=None)
@given(vx=st.floats(-5, 5), vy=st.floats(-5, 5), v0x=st.floats(-1.4, 1.4),
       v0y=st.floats(-1.4, 1.4))
def test_tracks_a_setpoint_within_the_limits(vx: float, vy: float, v0x: float, v0y: float) -> None:
    body = UgvBody(x=50.0, y=50.0, vx=v0x, vy=v0y)
    for tick in range(60):
        nxt = ugv_step(body, cmd(tick, vx, vy), tick, CFG, BIG)
        assert math.hypot(nxt.vx - body.vx, nxt.vy - body.vy) <= 2.0 * 0.1 + 1e-12
        assert math.hypot(nxt.vx, nxt.vy) <= 2.0 + 1e-12
        body = nxt
    scale = min(1.0, 2.0 / max(math.hypot(vx, vy), 1e-300))
    assert body.vx == pytest.approx(vx * scale, abs=1e-9)
    assert body.vy == pytest.approx(vy * scale, abs=1e-9)


def test_paper_scenario_robot_is_kinematic() -> None:
    assert UgvConfig().model == "kinematic"


@settings(max_examples=60, deadline=None)
@given(vx=st.floats(-5, 5), vy=st.floats(-5, 5), v0x=st.floats(-1.4, 1.4),
       v0y=st.floats(-1.4, 1.4))
def test_kinematic_reaches_the_setpoint_within_one_frame(vx: float, vy: float, v0x: float,
                                                         v0y: float) -> None:
    body = UgvBody(x=50.0, y=50.0, vx=v0x, vy=v0y)
    nxt = ugv_step(body, cmd(0, vx, vy), 0, KINEMATIC, BIG)
    scale = min(1.0, 2.0 / max(math.hypot(vx, vy), 1e-300))
    assert (nxt.vx, nxt.vy) == pytest.approx((vx * scale, vy * scale), abs=1e-12)
    # the setpoint is the velocity over the frame: p1 = p0 + v1 dt
    assert (nxt.x, nxt.y) == pytest.approx((50.0 + nxt.vx * 0.1, 50.0 + nxt.vy * 0.1))


def test_kinematic_failsafe_stops_at_once() -> None:
    body = UgvBody(x=50.0, y=50.0)
    for tick in range(13):
        body = ugv_step(body, cmd(0, 1.0, 0.0) if tick == 0 else None, tick, KINEMATIC, BIG)
    # in force through frame 10 (1.0 s), then at rest from frame 11 on
    assert body.vx == 0.0
    assert body.x == pytest.approx(50.0 + 11 * 0.1)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=10),
       st.floats(0.2, 3.0))
def test_rover_respects_acceleration_speed_and_turn_limits(
        setpoints: list[tuple[float, float]], yaw_rate: float) -> None:
    cfg = UgvConfig(start=(50.0, 50.0), model="rover", max_speed=2.0, max_acceleration=2.0,
                    max_yaw_rate=yaw_rate)
    body = UgvBody(x=50.0, y=50.0)
    for tick in range(80):
        vx, vy = setpoints[(tick // 8) % len(setpoints)]
        nxt = ugv_step(body, cmd(tick, vx, vy), tick, cfg, BIG)
        assert math.hypot(nxt.vx - body.vx, nxt.vy - body.vy) <= 2.0 * 0.1 + 1e-12
        assert math.hypot(nxt.vx, nxt.vy) <= 2.0 + 1e-12
        if math.hypot(body.vx, body.vy) > 1e-6 and math.hypot(nxt.vx, nxt.vy) > 1e-6:
            turn = abs(math.remainder(math.atan2(nxt.vy, nxt.vx)
                                      - math.atan2(body.vy, body.vx), math.tau))
            assert turn <= yaw_rate * 0.1 + 1e-9
        body = nxt


def test_rover_turn_limit_binds_on_a_right_angle() -> None:
    body = UgvBody(x=50.0, y=50.0, vx=0.5, vy=0.0)
    nxt = ugv_step(body, cmd(0, 0.0, 0.5), 0, TURNING, BIG)
    assert math.atan2(nxt.vy, nxt.vx) == pytest.approx(0.1)  # ω dt = 1 rad/s x 0.1 s


def test_limit_turn_keeps_speed_and_passes_small_turns() -> None:
    assert limit_turn((1.0, 0.0), (0.0, 2.0), 0.5) == pytest.approx(
        (2.0 * math.cos(0.5), 2.0 * math.sin(0.5)))
    assert limit_turn((1.0, 0.0), (1.0, 0.1), 0.5) == (1.0, 0.1)
    assert limit_turn((0.0, 0.0), (0.0, 2.0), 0.1) == (0.0, 2.0)  # from rest: any heading


def test_trapezoidal_integration_from_rest() -> None:
    body = ugv_step(initial_ugv(CFG), cmd(0, 2.0, 0.0), 0, CFG, BIG)
    assert body.vx == pytest.approx(0.2)
    assert body.x == pytest.approx(50.0 + 0.5 * 0.2 * 0.1)  # (v0 + v1) dt / 2
    assert body.yaw == pytest.approx(0.0)


def test_setpoint_stays_in_force_then_failsafe_brakes_to_a_stop() -> None:
    body = UgvBody(x=50.0, y=50.0, vx=1.0, vy=0.0)
    speeds = []
    for tick in range(30):
        body = ugv_step(body, cmd(0, 1.0, 0.0) if tick == 0 else None, tick, CFG, BIG)
        speeds.append(math.hypot(body.vx, body.vy))
    # frames 0..10 are within 1.0 s of the setpoint: it stays in force
    assert speeds[:11] == [1.0] * 11
    assert not failsafe_active(body, 10, CFG, 0.1)
    assert failsafe_active(body, 11, CFG, 0.1)
    # then max deceleration: 0.2 m/s per frame, to rest, and it stays at rest
    assert speeds[11:16] == pytest.approx([0.8, 0.6, 0.4, 0.2, 0.0], abs=1e-12)
    assert speeds[16:] == [0.0] * 14


def test_a_new_setpoint_resets_the_failsafe() -> None:
    body = UgvBody(x=50.0, y=50.0, vx=1.0)
    for tick in range(40):
        body = ugv_step(body, cmd(tick, 1.0, 0.0) if tick % 10 == 0 else None, tick, CFG, BIG)
        assert body.vx == 1.0


def test_non_finite_setpoint_is_ignored() -> None:
    body = ugv_step(UgvBody(x=50.0, y=50.0), cmd(0, 1.0, 0.0), 0, CFG, BIG)
    body = ugv_step(body, cmd(1, math.nan, 0.0), 1, CFG, BIG)
    assert body.setpoint == (1.0, 0.0)
    assert body.setpoint_tick == 0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=20))
def test_stays_in_the_map(setpoints: list[tuple[float, float]]) -> None:
    small = MapConfig(width=4.0, height=3.0, dt=0.1)
    body = UgvBody(x=2.0, y=1.5)
    for tick in range(200):
        vx, vy = setpoints[(tick // 10) % len(setpoints)]
        body = ugv_step(body, cmd(tick, vx, vy), tick, CFG, small)
        assert 0.0 <= body.x <= 4.0
        assert 0.0 <= body.y <= 3.0


def test_wall_stops_the_outward_motion_and_yaw_follows_velocity() -> None:
    body = UgvBody(x=0.05, y=2.0, vx=-1.0, vy=1.0)
    body = ugv_step(body, cmd(0, -1.0, 1.0), 0, CFG, MapConfig(width=4.0, height=4.0))
    assert body.x == 0.0
    assert body.vx == 0.0
    assert body.vy == 1.0
    assert body.yaw == pytest.approx(math.pi / 2)
    state = body.vehicle_state
    assert (state.x, state.y, state.z, state.yaw) == (0.0, body.y, 0.0, body.yaw)


# ------------------------------------------------------------------ the arming gate

def test_a_disarmed_body_takes_no_setpoint() -> None:
    body = initial_ugv(KINEMATIC, armed=False)
    for tick in range(5):
        body = ugv_step(body, cmd(tick, 1.0, 0.0), tick, KINEMATIC, BIG)
    assert (body.x, body.y, body.vx, body.vy) == (50.0, 50.0, 0.0, 0.0)
    assert (body.setpoint, body.setpoint_tick, body.armed) == ((0.0, 0.0), 0, False)


def test_arming_starts_fresh_at_that_frame_and_the_next_setpoint_drives() -> None:
    body = arm_ugv(initial_ugv(KINEMATIC, armed=False), True, 7)
    assert (body.armed, body.setpoint, body.setpoint_tick) == (True, (0.0, 0.0), 7)
    body = ugv_step(body, cmd(7, 1.0, 0.0), 7, KINEMATIC, BIG)
    assert (body.vx, body.x) == (1.0, pytest.approx(50.1))
    assert arm_ugv(body, True, 9) is body  # arming an armed body changes nothing


def test_disarming_brakes_the_rover_at_max_deceleration_and_rearming_forgets_the_setpoint(
        ) -> None:
    body = UgvBody(x=50.0, y=50.0, vx=1.0, setpoint=(1.0, 0.0))
    body = arm_ugv(body, False, 0)
    speeds = []
    for tick in range(6):
        body = ugv_step(body, cmd(tick, 1.0, 0.0), tick, CFG, BIG)
        speeds.append(body.vx)
    assert speeds == pytest.approx([0.8, 0.6, 0.4, 0.2, 0.0, 0.0], abs=1e-12)
    assert body.setpoint == (1.0, 0.0)  # the old one, not taken up again on arming:
    body = ugv_step(arm_ugv(body, True, 6), None, 6, CFG, BIG)
    assert (body.vx, body.setpoint) == (0.0, (0.0, 0.0))


def test_the_world_starts_armed_in_process_and_disarmed_when_asked() -> None:
    scenario = Scenario()
    assert World(scenario).armed
    world = World(scenario, armed=False)
    go = VelocityCommand(0, 0.0, 1.0, 1.0)
    truth, _ = world.step(go)
    assert (truth.ugv.x, truth.ugv.y) == scenario.ugv.start
    world.arm(True)
    truth, _ = world.step(VelocityCommand(1, 0.1, 1.0, 1.0))
    assert world.armed
    assert truth.ugv.x > scenario.ugv.start[0]
