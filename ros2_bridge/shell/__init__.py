"""The bridge's I/O: the DDS participant and the MAVLink commander on Zenoh."""
