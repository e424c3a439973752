"""The only code every process shares: messages, codec, keys, MAVLink helpers, scenario."""

from protocol.codec import decode, encode
from protocol.errors import (
    CosimError,
    DecodeError,
    ExitCode,
    ProtocolError,
    ScenarioError,
    SchemaVersionError,
)
from protocol.keys import RunKeys
from protocol.messages import (
    SCHEMA_VERSION,
    EventKind,
    ObstacleTruth,
    PlanState,
    Track,
    TrackList,
    TrackStatus,
    VehicleState,
    VelocityCommand,
    WorldEvent,
    WorldTruth,
)
from protocol.scenario import Scenario, load_scenario, with_overrides

__all__ = [
    "SCHEMA_VERSION",
    "CosimError",
    "DecodeError",
    "EventKind",
    "ExitCode",
    "ObstacleTruth",
    "PlanState",
    "ProtocolError",
    "RunKeys",
    "Scenario",
    "ScenarioError",
    "SchemaVersionError",
    "Track",
    "TrackList",
    "TrackStatus",
    "VehicleState",
    "VelocityCommand",
    "WorldEvent",
    "WorldTruth",
    "decode",
    "encode",
    "load_scenario",
    "with_overrides",
]
