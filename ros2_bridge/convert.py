"""Protocol messages as ROS 2 message values: the frames, axes and stamps ROS 2 expects.

ROS 2 maps are ENU (REP 103: x east, y north, z up) where this project's map is local NED
(x north, y east, z down), the frame MAVLink and mavros convert from the same way:
``(x, y, z)_enu = (y, x, -z)_ned`` and ``yaw_enu = pi/2 - yaw_ned``. Bodies are FLU (x
forward, y left, z up). The tf tree is REP 105's: ``map -> odom`` (identity here: the
simulation's odometry does not drift), ``odom -> base_link`` (the UGV), and ``map -> uav``
(the helper drone). Every stamp is simulation time (``use_sim_time`` nodes read
``/clock``), so a lockstep run stamps the same values on every machine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from protocol.messages import PlanState, Track, TrackList, VehicleState, WorldTruth
from ros2_bridge.msgs import (
    BoundingBox3D,
    Clock,
    Detection3D,
    Detection3DArray,
    Header,
    ObjectHypothesis,
    ObjectHypothesisWithPose,
    Odometry,
    Path,
    Point,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    Quaternion,
    TFMessage,
    Time,
    Transform,
    TransformStamped,
    Twist,
    TwistWithCovariance,
    Vector3,
)

__all__ = [
    "BASE_LINK", "MAP", "ODOM", "UAV", "clock_of", "detections_of", "enu", "odometry_of",
    "path_of", "pose_of", "static_transforms", "stamp", "transforms_of", "uav_pose_of",
    "yaw_enu",
]

MAP, ODOM, BASE_LINK, UAV = "map", "odom", "base_link", "uav"
"""tf frame ids (REP 105 names for the first three)."""
NS = 1_000_000_000


def stamp(t: float) -> Time:
    """Simulation time ``t`` (s) as builtin_interfaces/Time, rounded to the nanosecond."""
    ns = round(t * NS)
    return Time(sec=ns // NS, nanosec=ns % NS)


def enu(x: float, y: float, z: float = 0.0) -> tuple[float, float, float]:
    """A NED point (m) in ENU: the axes swap, z flips (exact in floating point)."""
    return y, x, -z


def yaw_enu(yaw: float) -> float:
    """A NED heading (rad, clockwise from north) as an ENU yaw (counter-clockwise from east)."""
    return math.pi / 2 - yaw


def _quaternion(yaw: float) -> Quaternion:
    # q = (0, 0, sin(yaw/2), cos(yaw/2)): a rotation about z only
    return Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def pose_of(state: VehicleState) -> Pose:
    """The pose of a NED ``state`` in ENU (position and heading)."""
    x, y, z = enu(state.x, state.y, state.z)
    return Pose(position=Point(x=x, y=y, z=z), orientation=_quaternion(yaw_enu(state.yaw)))


def _header(t: float, frame_id: str) -> Header:
    return Header(stamp=stamp(t), frame_id=frame_id)


def clock_of(truth: WorldTruth) -> Clock:
    return Clock(clock=stamp(truth.t))


def odometry_of(truth: WorldTruth) -> Odometry:
    """nav_msgs/Odometry of the UGV: pose in ``odom``, twist in ``base_link`` (REP 105).

    The body twist is the NED velocity turned into the heading's frame: forward
    ``vx cos(yaw) + vy sin(yaw)``, left ``vx sin(yaw) - vy cos(yaw)``. The truth holds no
    yaw rate, so ``angular.z`` is 0; covariances are 0 (ground truth).
    """
    ugv = truth.ugv
    c, s = math.cos(ugv.yaw), math.sin(ugv.yaw)
    twist = Twist(linear=Vector3(x=ugv.vx * c + ugv.vy * s, y=ugv.vx * s - ugv.vy * c,
                                 z=-ugv.vz))
    return Odometry(header=_header(truth.t, ODOM), child_frame_id=BASE_LINK,
                    pose=PoseWithCovariance(pose=pose_of(ugv)),
                    twist=TwistWithCovariance(twist=twist))


def _transform(t: float, parent: str, child: str, pose: Pose) -> TransformStamped:
    p, q = pose.position, pose.orientation
    return TransformStamped(header=_header(t, parent), child_frame_id=child,
                            transform=Transform(translation=Vector3(x=p.x, y=p.y, z=p.z),
                                                rotation=q))


def transforms_of(truth: WorldTruth) -> TFMessage:
    """The frame's moving transforms: ``odom -> base_link`` and ``map -> uav``."""
    return TFMessage(transforms=[
        _transform(truth.t, ODOM, BASE_LINK, pose_of(truth.ugv)),
        _transform(truth.t, MAP, UAV, pose_of(truth.uav))])


def static_transforms() -> TFMessage:
    """``map -> odom``, the identity: published once on ``/tf_static`` (transient local)."""
    return TFMessage(transforms=[_transform(0.0, MAP, ODOM, Pose())])


def uav_pose_of(truth: WorldTruth) -> PoseStamped:
    return PoseStamped(header=_header(truth.t, MAP), pose=pose_of(truth.uav))


def _position_covariance(cov: Sequence[float]) -> list[float]:
    """The 6x6 pose covariance of a track: its (x, y) block in ENU order, zero elsewhere.

    The track's covariance is 4x4 over NED (x, y, vx, vy); ENU x is NED y, so the block
    ``[[Pxx, Pxy], [Pyx, Pyy]]_enu`` is ``[[P11, P10], [P01, P00]]_ned``. A planar track
    knows nothing of z or attitude: those rows stay 0, as the type has no "unknown".
    """
    out = [0.0] * 36
    if len(cov) == 16:
        out[0], out[1], out[6], out[7] = cov[5], cov[4], cov[1], cov[0]
    return out


def _detection(tracks: TrackList, track: Track) -> Detection3D:
    x, y, _ = enu(track.x, track.y)
    pose = Pose(position=Point(x=x, y=y))
    hypothesis = ObjectHypothesisWithPose(
        hypothesis=ObjectHypothesis(class_id=str(track.status), score=1.0),
        pose=PoseWithCovariance(pose=pose, covariance=_position_covariance(track.covariance)))
    d = 2 * track.radius
    return Detection3D(header=_header(tracks.t, MAP), results=[hypothesis],
                       bbox=BoundingBox3D(center=pose, size=Vector3(x=d, y=d, z=d)),
                       id=str(track.id))


def detections_of(tracks: TrackList) -> Detection3DArray:
    """vision_msgs/Detection3DArray of the drone's tracks, in ``map``.

    One Detection3D per track: ``id`` the track id, one hypothesis whose ``class_id`` is
    the track status (``tentative`` or ``confirmed``) and whose pose carries the
    position covariance; the box is the obstacle's disc (diameter on every side). The
    type has no velocity: a consumer that needs it differentiates, or reads MAVLink.
    """
    return Detection3DArray(header=_header(tracks.t, MAP),
                            detections=[_detection(tracks, tr) for tr in tracks.tracks])


def path_of(plan: PlanState, waypoints: Sequence[tuple[float, float]]) -> Path:
    """nav_msgs/Path of what the UGV heads for: the intermediate target while the planner
    detours around an obstacle, then the waypoints still ahead, in ``map``."""
    ahead = [tuple(plan.intermediate_target)] if len(plan.intermediate_target) == 2 else []
    ahead += [tuple(w) for w in waypoints[plan.waypoint_index:]]
    poses = []
    for px, py in ahead:
        x, y, _ = enu(px, py)
        poses.append(PoseStamped(header=_header(plan.t, MAP),
                                 pose=Pose(position=Point(x=x, y=y))))
    return Path(header=_header(plan.t, MAP), poses=poses)
