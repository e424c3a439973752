"""The I/O half of protocol: Zenoh sessions, process shells, identities, certificates."""
