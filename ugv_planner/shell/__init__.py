"""ugv_planner process shell: the MAVLink/Zenoh link of the companion computer."""
