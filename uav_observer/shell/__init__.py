"""uav_observer process shell: where the drone's pose comes from (I/O lives here)."""
