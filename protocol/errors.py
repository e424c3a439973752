"""The project's exception tree: one base, one branch per kind of bad input."""

from __future__ import annotations

__all__ = [
    "CosimError",
    "DecodeError",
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
