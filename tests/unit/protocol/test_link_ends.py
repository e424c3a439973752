"""Where the links are consumed: the autopilot's command link, the observer's pose link,
and the realtime sending side on an injected wall clock."""

from __future__ import annotations

import numpy as np

from protocol.links import (
    CommandLink,
    Feed,
    HeldMessages,
    LinkConfig,
    PoseLink,
    held_messages,
    link_rng,
    setpoint_size,
    state_size,
)
from protocol.messages import VehicleState, VelocityCommand
from protocol.scenario import Scenario, with_overrides

DT = 0.1


def _command(k: int) -> VelocityCommand:
    return VelocityCommand(k, round(k * DT, 9), 1.0 + k, 0.0)


def test_a_perfect_command_link_hands_every_setpoint_over() -> None:
    link = CommandLink(Scenario())
    assert link.feed.channel.perfect  # no stage: the same code, the identity
    assert [link.deliver(_command(k), k * DT) for k in range(5)] == [_command(k)
                                                                    for k in range(5)]
    assert link.deliver(None, 0.5) is None


def test_the_command_link_gives_a_setpoint_only_when_a_newer_one_arrived() -> None:
    scenario = with_overrides(Scenario(), {"links.command.loss": 0.3,
                                           "links.command.delay": 0.15,
                                           "links.command.jitter": 0.1, "seed": 3})
    link = CommandLink(scenario)
    got = [link.deliver(_command(k), k * DT) for k in range(300)]
    arrived = [c for c in got if c is not None]
    assert link.feed is not None
    counts = link.feed.summary()
    assert counts["lost"] > 50
    assert 0 < len(arrived) < 300
    ticks = [c.tick for c in arrived]
    assert ticks == sorted(set(ticks))  # each new, never an older one
    # each setpoint arrives at least the fixed delay after it was sent
    assert all(c.tick <= k - 2 for k, c in enumerate(got) if c is not None)
    # the same seed gives the same deliveries
    again = CommandLink(scenario)
    assert [again.deliver(_command(k), k * DT) for k in range(300)] == got


def test_a_frame_without_a_setpoint_still_collects_what_is_in_flight() -> None:
    link = CommandLink(with_overrides(Scenario(), {"links.command.delay": 0.2}))
    assert link.deliver(_command(0), 0.0) is None
    assert link.deliver(None, 0.1) is None
    assert link.deliver(None, 0.2) == _command(0)
    assert link.deliver(None, 0.3) is None


def test_feed_collect_is_step_without_sending() -> None:
    config = LinkConfig(delay=0.25, jitter=0.1)
    a: Feed[int] = Feed(config, link_rng(1, "tracks"), 1.0)
    b: Feed[int] = Feed(config, link_rng(1, "tracks"), 1.0)
    a.step(0, 0.0, 0.0)
    b.step(0, 0.0, 0.0)
    for k in range(1, 10):
        assert a.collect(k * DT) == b.collect(k * DT)
    assert a.newest == (0.0, 0)
    assert a.summary() == b.summary()


def _pose(k: int) -> VehicleState:
    return VehicleState(float(k), 0.0, -10.0, 1.0, 0.0, 0.0, 0.0)


def test_the_pose_link_holds_the_newest_pose_and_none_before_the_first() -> None:
    link = PoseLink(with_overrides(Scenario(), {"links.uav_pose.delay": 0.3,
                                                "links.uav_pose.loss": 0.2, "seed": 2}))
    held = [link.pose(_pose(k), k * DT) for k in range(200)]
    assert held[:3] == [None, None, None]  # 0.3 s: frame 0's pose arrives in frame 3
    xs = [p.x for p in held if p is not None]
    assert xs == sorted(xs)
    assert all(p is None or p.x <= k - 3 for k, p in enumerate(held))
    assert link.feed is not None
    assert link.feed.summary()["lost"] > 10
    assert PoseLink(Scenario()).pose(_pose(4), 0.4) == _pose(4)


def test_bandwidth_on_the_mavlink_links_counts_the_frames_bytes() -> None:
    assert 40 < setpoint_size(_command(3)) < 80
    assert 30 < state_size(_pose(3), 0.3) < 140
    # 200 B/s carries about 4 pose frames (46 B) a second of the 10 sent: the queue overflows
    link = PoseLink(with_overrides(Scenario(), {"links.uav_pose.bandwidth": 200.0,
                                                "links.uav_pose.queue": 2}))
    for k in range(100):
        link.pose(_pose(k), k * DT)
    assert link.feed is not None
    assert link.feed.summary()["overflow"] > 30


class FakeClock:
    """Wall time that moves only when told."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_held_messages_are_due_at_their_arrival_on_the_wall_clock() -> None:
    clock = FakeClock()
    held: HeldMessages[str] = HeldMessages(LinkConfig(delay=0.5), link_rng(1, "tracks"),
                                           late_after=1.0)
    assert held.next_due() is None
    assert held.offer("a", clock())
    clock.now += 0.2
    assert held.offer("b", clock())
    assert held.next_due() == 100.5
    clock.now = 100.49
    assert held.due(clock()) == []
    clock.now = 100.5
    assert held.due(clock()) == ["a"]
    assert held.next_due() == 100.7
    clock.now = 101.0
    assert held.due(clock()) == ["b"]
    assert held.next_due() is None
    assert held.summary() == {"sent": 2, "lost": 0, "overflow": 0, "delivered": 2,
                              "late": 0, "reordered": 0}


def test_speed_factor_scales_the_simulated_delay_to_wall_time() -> None:
    held: HeldMessages[int] = HeldMessages(LinkConfig(delay=0.4), link_rng(1, "tracks"),
                                           late_after=1.0, speed_factor=2.0)
    held.offer(1, 10.0)
    next_due = held.next_due()
    assert next_due is not None
    assert abs(next_due - 10.2) < 1e-9  # 0.4 simulated s at twice wall speed
    assert held.due(10.19) == []
    assert held.due(10.2 + 1e-9) == [1]


def test_held_messages_lose_reorder_and_count_like_the_feed() -> None:
    config = LinkConfig(delay=0.05, jitter=0.3, loss=0.2, burst_length=2.0, reorder=True)
    held: HeldMessages[int] = HeldMessages(config, link_rng(6, "tracks"), late_after=0.3)
    feed: Feed[int] = Feed(config, link_rng(6, "tracks"), late_after=0.3)
    out: list[int] = []
    for k in range(500):
        held.offer(k, k * DT)
        feed.step(k, k * DT, k * DT)
        out.extend(held.due(k * DT))
    got, counts = held.summary(), feed.summary()
    # the same stream draws the same losses and arrivals as the lockstep feed
    assert {k: got[k] for k in ("sent", "lost", "delivered", "late")} == \
        {k: counts[k] for k in ("sent", "lost", "delivered", "late")}
    assert got["lost"] > 50
    assert got["reordered"] > 0
    assert out != sorted(out)
    assert len(out) == got["delivered"]


def test_realtime_sending_sides_carry_their_links_stages() -> None:
    assert held_messages(Scenario(), "tracks").channel.perfect
    scenario = with_overrides(Scenario(), {"links.command.loss": 0.1,
                                           "timing.speed_factor": 2.0})
    command = held_messages(scenario, "command")
    assert command is not None
    assert command.speed == 2.0
    assert command.late_after == scenario.ugv.setpoint_timeout
    assert held_messages(scenario, "tracks").channel.perfect
    assert not command.channel.perfect
    assert np.isfinite(command.late_after)


def test_georeferencing_with_a_held_pose_is_the_rigid_motion_between_the_poses() -> None:
    import math

    from protocol.links import georeferenced
    from protocol.messages import ObstacleTruth
    from uav_observer.sensor import footprint_of

    obstacles = tuple(ObstacleTruth(i, float(x), float(y), 1.0, 0.5, 0.4)
                      for i, (x, y) in enumerate([(3, 4), (-2, 1), (16, -3), (0.5, 0.5)]))
    true = VehicleState(1.0, 2.0, -10.0, 1.0, 0.0, 0.0, 0.3)
    assert georeferenced(obstacles, true, true) is obstacles
    moved = VehicleState(2.5, 1.0, -10.0, 1.0, 0.0, 0.0, 0.3)
    shifted = georeferenced(obstacles, true, moved)
    assert [(round(o.x - p.x, 9), round(o.y - p.y, 9)) for o, p in
            zip(shifted, obstacles, strict=True)] == [(1.5, -1.0)] * 4
    assert [(o.vx, o.vy, o.radius, o.id) for o in shifted] == \
        [(p.vx, p.vy, p.radius, p.id) for p in obstacles]
    turned = VehicleState(2.5, 1.0, -10.0, 1.0, 0.0, 0.0, 0.3 + math.pi / 2)
    placed = georeferenced(obstacles, true, turned)
    # a quarter turn: the offset from the drone turns with it, and so does the velocity
    assert abs(placed[0].x - (2.5 - (4 - 2.0))) < 1e-9
    assert abs(placed[0].y - (1.0 + (3 - 1.0))) < 1e-9
    assert abs(placed[0].vx + 0.5) < 1e-9
    assert abs(placed[0].vy - 1.0) < 1e-9
    # what the camera sees from the true pose lies in the held pose's footprint
    camera = with_overrides(Scenario(), {"sensor.footprint": "camera"}).sensor
    seen = footprint_of(camera, true).contains(np.array([(o.x, o.y) for o in obstacles]))
    held = footprint_of(camera, turned).contains(np.array([(o.x, o.y) for o in placed]))
    assert (seen == held).all()
    assert seen.any()
    assert not seen.all()
