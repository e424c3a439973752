"""The project's exception tree: one base, one branch per kind of bad input."""

from __future__ import annotations

from enum import IntEnum

__all__ = [
    "CosimError",
    "DecodeError",
    "OUTCOME_EXIT",
    "ExitCode",
    "PeerUnavailable",
    "ProtocolError",
    "ScenarioError",
    "SchemaVersionError",
]


class CosimError(Exception):
    """Base of every error the co-simulation raises on purpose."""


class ProtocolError(CosimError):
    """A message, payload or frame that does not follow the protocol.

    The message names the offending field (dotted path) and the reason, so a dropped
    sample can be logged in one line that says what was wrong.
    """


class DecodeError(ProtocolError):
    """Bytes that could not be turned into a valid message."""


class SchemaVersionError(DecodeError):
    """A payload whose schema version this build does not understand."""


class PeerUnavailable(CosimError):
    """A process this one needs (world_sim, a router) did not answer in time."""


class ScenarioError(CosimError):
    """A scenario file or override that is missing, malformed or out of range."""


class ExitCode(IntEnum):
    """The exit status of every process and command, in one place.

    world_sim's status is the episode's outcome (0, 3, 4), and so is that of ``cosim run``
    and ``cosim up``; the launcher adds 6 and 7 for the processes it watches.
    """

    SUCCESS = 0
    """The episode reached the goal (world_sim), or the command did its work."""
    BAD_INPUT = 2
    """A bad flag, scenario, endpoint or file: one logged line says which."""
    COLLISION = 3
    """The UGV hit an obstacle."""
    TIMEOUT = 4
    """The UGV did not reach the goal within ``timing.max_time``."""
    PEER_UNAVAILABLE = 5
    """A process this one needs (world_sim, a router, the other processes) never came."""
    CHILD_DIED = 6
    """A process the launcher started (the recorder too) died or crashed."""
    RECORDING_INCOMPLETE = 7
    """The recorder missed frames world_sim published (or could not write them)."""
    NO_GLOBAL_PATH = 8
    """``global_path.enabled`` and the terrain leaves no path at the required clearance
    from the start to a waypoint (ugv_planner/global_path.py): nothing was driven."""
    STOPPED = 130
    """SIGINT or SIGTERM (128 + SIGINT, the shell's convention)."""

    @classmethod
    def of_outcome(cls, outcome: str) -> ExitCode:
        """The status of an episode's outcome: ``success``, ``collision`` or ``timeout``."""
        return OUTCOME_EXIT[outcome]


OUTCOME_EXIT = {"success": ExitCode.SUCCESS, "collision": ExitCode.COLLISION,
                "timeout": ExitCode.TIMEOUT, "no_global_path": ExitCode.NO_GLOBAL_PATH}
"""Exit status by episode outcome (world_sim's, so that of ``cosim run`` and ``cosim up``)."""


class NoGlobalPath(CosimError):
    """No collision-free path at the required clearance between two points (the
    global planner's outcome, exit status :attr:`ExitCode.NO_GLOBAL_PATH`)."""
