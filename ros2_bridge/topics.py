"""The bridge's DDS topics: ROS 2 names (``rt/`` + the topic), types and QoS.

ROS 2 puts topic ``/x`` on the DDS topic ``rt/x`` (design.ros2.org, "Topic and Service
name mapping to DDS"). The QoS is what the ROS 2 publishers of the same data use
(docs/ros2.md has the sources): rclcpp's default profile (reliable, volatile, keep last
10) for streams, tf2's dynamic broadcaster (keep last 100) for ``/tf``, and transient
local (keep last 1) for what a late joiner must still get: ``/tf_static`` and ``/map``
(map_server's and slam_toolbox's map QoS). A
reliable writer matches best-effort readers too (``/clock`` readers, SensorDataQoS), so
every writer here is reliable.
"""

from __future__ import annotations

from dataclasses import dataclass

from cyclonedds.core import Policy, Qos

from ros2_bridge.msgs import (
    Clock,
    Detection3DArray,
    OccupancyGrid,
    Odometry,
    Path,
    PoseStamped,
    TFMessage,
    Twist,
    TwistStamped,
)

__all__ = ["CMD_VEL", "PUBLISHED", "Topic", "dds_name", "qos_of"]


@dataclass(frozen=True, slots=True)
class Topic:
    """One ROS 2 topic: its name, message type and QoS (keep-last ``depth``)."""

    name: str
    type: type
    depth: int = 10
    transient_local: bool = False

    @property
    def dds(self) -> str:
        return dds_name(self.name)


def dds_name(ros_name: str) -> str:
    """``/ugv/odom`` -> ``rt/ugv/odom`` (ROS 2's prefix for topics)."""
    return "rt/" + ros_name.lstrip("/")


def qos_of(topic: Topic) -> Qos:
    """Reliable, keep last ``depth``; transient local when a late joiner needs the last
    sample, else volatile."""
    durability = (Policy.Durability.TransientLocal if topic.transient_local
                  else Policy.Durability.Volatile)
    return Qos(Policy.Reliability.Reliable(max_blocking_time=100_000_000),
               Policy.History.KeepLast(topic.depth), durability)


CLOCK = Topic("/clock", Clock, depth=1)
TF = Topic("/tf", TFMessage, depth=100)
TF_STATIC = Topic("/tf_static", TFMessage, depth=1, transient_local=True)
ODOM = Topic("/ugv/odom", Odometry)
UAV_POSE = Topic("/uav/pose", PoseStamped)
TRACKS = Topic("/uav/tracks", Detection3DArray)
PLAN = Topic("/ugv/plan", Path)
MAP = Topic("/map", OccupancyGrid, depth=1, transient_local=True)
PUBLISHED = {t.name: t for t in (CLOCK, TF, TF_STATIC, ODOM, UAV_POSE, TRACKS, PLAN, MAP)}
"""What the bridge writes, by ROS 2 name."""
CMD_VEL = (Topic("/cmd_vel", Twist), Topic("/cmd_vel", TwistStamped))
"""What it reads: /cmd_vel as Twist (Nav2 up to Jazzy's default) or TwistStamped."""
