"""Who may command the UGV: the MAVLink system/component that armed it, and the GCS.

An unsecured run lets anyone on the network publish on ``ugv/mavlink/command``, so the
autopilot does what a real one does: it follows the system that armed it and nobody
else. A setpoint or COMMAND_LONG from any other system/component is dropped, counted
and logged (the first from each source, then every ``LOG_EVERY``-th). The configured GCS
(``--gcs SYSTEM/COMPONENT``) may always arm or disarm; once it disarms, only it may arm
again. This stops forgers with another id; a forger who copies the planner's ids is
stopped by MAVLink 2 signing (``--mavlink-key``, checked before this rule in
world_sim.shell.intake) and by ``--secure`` (docs/security.md).
"""

from __future__ import annotations

import logging

__all__ = ["Authority", "parse_source"]

Source = tuple[int, int]
"""(MAVLink system id, component id) of a frame's sender."""
LOG_EVERY = 100


def parse_source(text: str) -> Source:
    """``SYSTEM/COMPONENT`` (e.g. ``255/190``) as a pair of ids in 1..255."""
    try:
        system, component = (int(v) for v in text.split("/"))
    except ValueError:
        raise ValueError(f"{text!r} is not SYSTEM/COMPONENT, e.g. 255/190") from None
    if not (1 <= system <= 255 and 0 <= component <= 255):
        raise ValueError(f"{text!r}: system must be 1-255, component 0-255")
    return system, component


class Authority:
    """The commander (who armed the vehicle) and the count of rejected frames."""

    def __init__(self, log: logging.Logger, gcs: Source | None = None) -> None:
        self.log, self.gcs = log, gcs
        self.commander: Source | None = None
        self.forged = 0
        self._seen: dict[Source, int] = {}

    def may_arm(self, source: Source, arm: bool) -> bool:
        """Whether ``source`` may arm (``arm``) or disarm; the first to arm commands."""
        if source == self.gcs:
            self.commander = source
            return True
        if self.commander is None and arm:
            self.commander = source
            self.log.info("commander is system %d component %d", *source)
            return True
        return self._check(source, "COMMAND_LONG")

    def may_command(self, source: Source, what: str) -> bool:
        """Whether a setpoint (``what``) from ``source`` is obeyed."""
        return self._check(source, what)

    def _check(self, source: Source, what: str) -> bool:
        if source == self.commander:
            return True
        self.forged += 1
        seen = self._seen[source] = self._seen.get(source, 0) + 1
        if seen == 1 or seen % LOG_EVERY == 0:
            self.log.warning("dropped %s from system %d component %d (commander: %s): %d "
                             "from it so far", what, *source, self.commander, seen)
        return False
