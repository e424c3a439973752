"""world_sim process shell: Zenoh publishers and MAVLink telemetry (I/O lives here)."""
