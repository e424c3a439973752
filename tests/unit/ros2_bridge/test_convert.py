"""NED protocol messages as ENU ROS 2 values: axes, stamps, tf tree, covariance order."""

import math

import pytest

from protocol.messages import ObstacleTruth, PlanState, Track, TrackList, VehicleState, WorldTruth
from ros2_bridge.convert import (
    clock_of,
    detections_of,
    odometry_of,
    path_of,
    stamp,
    static_transforms,
    transforms_of,
    uav_pose_of,
)
from ros2_bridge.msgs import Detection3DArray, Odometry


def truth(yaw: float = 0.0, vx: float = 0.0, vy: float = 0.0) -> WorldTruth:
    return WorldTruth(7, 0.7, 0, (ObstacleTruth(1, 5.0, 5.0, 0.0, 1.0, 0.25),),
                      VehicleState(1.0, 2.0, 0.0, vx, vy, 0.0, yaw),
                      VehicleState(5.0, 6.0, -12.0))


def heading(q: object) -> float:
    return 2 * math.atan2(q.z, q.w)  # type: ignore[attr-defined]


def test_stamp_is_simulation_time_to_the_nanosecond() -> None:
    assert (stamp(0.7).sec, stamp(0.7).nanosec) == (0, 700_000_000)
    assert (stamp(12.3).sec, stamp(12.3).nanosec) == (12, 300_000_000)
    assert clock_of(truth()).clock == stamp(0.7)


def test_odometry_is_enu_with_the_north_heading_along_enu_y() -> None:
    odom = odometry_of(truth(yaw=0.0, vx=1.5))  # heading north at 1.5 m/s
    p = odom.pose.pose.position
    assert (p.x, p.y, p.z) == (2.0, 1.0, -0.0)
    assert heading(odom.pose.pose.orientation) == pytest.approx(math.pi / 2)
    assert odom.twist.twist.linear.x == pytest.approx(1.5)  # forward in base_link
    assert odom.twist.twist.linear.y == pytest.approx(0.0)
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")


def test_body_twist_of_a_rover_heading_east() -> None:
    odom = odometry_of(truth(yaw=math.pi / 2, vx=0.0, vy=1.0))
    assert odom.twist.twist.linear.x == pytest.approx(1.0)
    assert heading(odom.pose.pose.orientation) == pytest.approx(0.0, abs=1e-12)


def test_tf_tree_is_map_odom_base_link_and_map_uav() -> None:
    moving = [(t.header.frame_id, t.child_frame_id) for t in transforms_of(truth()).transforms]
    assert moving == [("odom", "base_link"), ("map", "uav")]
    assert [(t.header.frame_id, t.child_frame_id) for t in static_transforms().transforms] == [
        ("map", "odom")]
    uav = uav_pose_of(truth()).pose.position
    assert (uav.x, uav.y, uav.z) == (6.0, 5.0, 12.0)  # up is positive in ENU


def test_track_covariance_lands_in_the_enu_position_block() -> None:
    cov = tuple(float(i) for i in range(16))  # P[r][c] = 4r + c over (x, y, vx, vy) NED
    tracks = TrackList(3, 0.3, 0, (Track(9, 1.0, 4.0, 0.0, 0.0, cov, 0.3),))
    d = detections_of(tracks).detections[0]
    c = d.results[0].pose.covariance
    assert (c[0], c[1], c[6], c[7]) == (5.0, 4.0, 1.0, 0.0)  # [[Pyy, Pyx], [Pxy, Pxx]]
    assert sum(abs(v) for i, v in enumerate(c) if i not in (0, 1, 6, 7)) == 0.0
    assert (d.id, d.results[0].hypothesis.class_id) == ("9", "confirmed")
    assert (d.bbox.center.position.x, d.bbox.center.position.y) == (4.0, 1.0)
    assert d.bbox.size.x == pytest.approx(0.6)


def test_path_is_the_intermediate_target_then_the_waypoints_ahead() -> None:
    plan = PlanState(tick=5, t=0.5, case=2, intermediate_target=(3.0, 1.0), waypoint_index=1)
    path = path_of(plan, ((2.0, 2.0), (8.0, 9.0), (10.0, 10.0)))
    assert [(p.pose.position.x, p.pose.position.y) for p in path.poses] == [
        (1.0, 3.0), (9.0, 8.0), (10.0, 10.0)]
    straight = PlanState(tick=5, t=0.5, case=1, waypoint_index=2)
    assert len(path_of(straight, ((2.0, 2.0), (8.0, 9.0), (10.0, 10.0))).poses) == 1


def test_values_survive_cdr_round_trips() -> None:
    odom = odometry_of(truth(yaw=0.3, vx=1.0))
    assert Odometry.deserialize(odom.serialize()) == odom
    cov = tuple(float(i) for i in range(16))
    arr = detections_of(TrackList(3, 0.3, 0, (Track(9, 1.0, 4.0, 0.0, 0.0, cov, 0.3),)))
    assert Detection3DArray.deserialize(arr.serialize()) == arr
