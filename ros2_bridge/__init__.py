"""ROS 2 bridge: the co-simulation on a DDS domain as ROS 2 nodes see it, /cmd_vel back in.

The core converts protocol messages to ROS 2 message values (:mod:`ros2_bridge.convert`)
and a /cmd_vel twist into a velocity setpoint (:mod:`ros2_bridge.commander`); the
``cosim-ros2`` process (:mod:`ros2_bridge.process`) wires them to Zenoh and Cyclone DDS.
"""

from ros2_bridge.commander import CmdVel, CmdVelGate, map_velocity
from ros2_bridge.convert import (
    clock_of,
    detections_of,
    odometry_of,
    path_of,
    static_transforms,
    transforms_of,
    uav_pose_of,
)
from ros2_bridge.topics import CMD_VEL, PUBLISHED, Topic, dds_name, qos_of

__all__ = ["CMD_VEL", "PUBLISHED", "CmdVel", "CmdVelGate", "Topic", "clock_of", "dds_name",
           "detections_of", "map_velocity", "odometry_of", "path_of", "qos_of",
           "static_transforms", "transforms_of", "uav_pose_of"]
