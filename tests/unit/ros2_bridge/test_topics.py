"""ROS 2's DDS names and QoS for the bridge's topics."""

from cyclonedds.core import Policy

from ros2_bridge.topics import CMD_VEL, PUBLISHED, dds_name, qos_of


def test_topics_carry_ros2s_rt_prefix() -> None:
    assert dds_name("/ugv/odom") == "rt/ugv/odom"
    assert {t.dds for t in PUBLISHED.values()} == {
        "rt/clock", "rt/tf", "rt/tf_static", "rt/ugv/odom", "rt/uav/pose", "rt/uav/tracks",
        "rt/ugv/plan", "rt/map"}
    assert {t.dds for t in CMD_VEL} == {"rt/cmd_vel"}


def test_types_use_ros2s_dds_type_names() -> None:
    names = {t.name: t.type.__idl_typename__ for t in (*PUBLISHED.values(), *CMD_VEL)
             if t.name != "/cmd_vel"}
    assert names["/ugv/odom"] == "nav_msgs::msg::dds_::Odometry_"
    assert names["/tf"] == names["/tf_static"] == "tf2_msgs::msg::dds_::TFMessage_"
    assert names["/clock"] == "rosgraph_msgs::msg::dds_::Clock_"
    assert names["/map"] == "nav_msgs::msg::dds_::OccupancyGrid_"
    assert {t.type.__idl_typename__ for t in CMD_VEL} == {
        "geometry_msgs::msg::dds_::Twist_", "geometry_msgs::msg::dds_::TwistStamped_"}


def test_every_topic_is_reliable_and_only_tf_static_and_map_are_transient_local() -> None:
    for topic in PUBLISHED.values():
        qos = qos_of(topic)
        assert isinstance(qos[Policy.Reliability], Policy.Reliability.Reliable)
        local = qos[Policy.Durability] == Policy.Durability.TransientLocal
        assert local == (topic.name in ("/tf_static", "/map"))
    assert PUBLISHED["/map"].depth == 1
    assert (PUBLISHED["/tf"].depth, PUBLISHED["/ugv/odom"].depth) == (100, 10)
