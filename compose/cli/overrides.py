"""``--set key=value`` overrides and ``--seed`` on top of a scenario file (protocol.overrides)."""

from protocol.overrides import apply_overrides, parse_assignment, parse_value

__all__ = ["apply_overrides", "parse_assignment", "parse_value"]
