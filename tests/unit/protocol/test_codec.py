"""protocol.codec: round trips of every message, and every class of bad input rejected.

Bad payloads are built from a valid message's plain data (``msgpack.unpackb(encode(m))``),
changed at one dotted path, and packed again, so each test breaks exactly one thing.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import typing
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.codec import MAX_ITEMS, MAX_PAYLOAD_BYTES, MESSAGE_KINDS, decode, encode
from protocol.errors import DecodeError, ProtocolError, SchemaVersionError
from protocol.messages import (
    SCHEMA_VERSION,
    EventKind,
    Message,
    ObstacleTruth,
    PlanState,
    Track,
    TrackList,
    TrackStatus,
    VehicleState,
    WorldEvent,
    WorldTruth,
)

# ------------------------------------------------------------------ strategies

finite = st.floats(allow_nan=False, allow_infinity=False)
int64 = st.integers(min_value=-(2**63), max_value=2**63 - 1)
stamp = st.integers(min_value=0, max_value=2**63 - 1)

vehicle_states = st.builds(VehicleState, x=finite, y=finite, z=finite, vx=finite, vy=finite,
                           vz=finite, yaw=finite)
obstacles = st.builds(ObstacleTruth, id=int64, x=finite, y=finite, vx=finite, vy=finite,
                      radius=finite)
world_truths = st.builds(
    WorldTruth, tick=int64, t=finite, stamp_ns=stamp,
    obstacles=st.lists(obstacles, max_size=5).map(tuple),
    ugv=vehicle_states, uav=vehicle_states, waypoint_index=int64)
world_events = st.builds(
    WorldEvent, tick=int64, t=finite, stamp_ns=stamp, kind=st.sampled_from(EventKind),
    obstacle_id=int64, waypoint_index=int64, distance=finite)
covariances = st.lists(finite, min_size=16, max_size=16).map(tuple)
tracks = st.builds(Track, id=int64, x=finite, y=finite, vx=finite, vy=finite,
                   covariance=covariances, radius=finite,
                   status=st.sampled_from(TrackStatus), hits=int64, age=int64)
track_lists = st.builds(
    TrackList, tick=int64, t=finite, stamp_ns=stamp,
    tracks=st.lists(tracks, max_size=4).map(tuple), source_tick=int64, source_stamp_ns=stamp,
    source_t=finite)
plan_states = st.builds(
    PlanState, tick=int64, t=finite, stamp_ns=stamp, case=st.integers(-1, 6),
    most_critical_obstacle=int64,
    intermediate_target=st.one_of(st.just(()), st.tuples(finite, finite)),
    waypoint_index=int64, vx=finite, vy=finite)
messages = st.one_of(world_truths, world_events, track_lists, plan_states)

KIND_OF = {cls: name for name, cls in MESSAGE_KINDS.items()}


# ------------------------------------------------------------------ fixed samples

def _state(x: float = 1.0) -> VehicleState:
    return VehicleState(x, 2.0, -12.0, 0.5, -0.5, 0.0, 0.3)


def _track(i: int = 7, status: TrackStatus = TrackStatus.CONFIRMED) -> Track:
    cov = tuple(float(v) for v in np.eye(4).ravel() * 0.01)
    return Track(i, 3.0, 4.0, 0.1, -0.2, cov, 0.25, status, hits=4, age=9)


SAMPLES: dict[type[Any], Any] = {
    WorldTruth: WorldTruth(12, 1.2, 1_700_000_000_000_000_000,
                           (ObstacleTruth(0, 3.0, 4.0, 1.0, 0.0, 0.25),
                            ObstacleTruth(1, 6.0, 2.0, 0.0, -1.0, 0.3)),
                           _state(), _state(5.0), waypoint_index=1),
    WorldEvent: WorldEvent(30, 3.0, 5, EventKind.COLLISION, obstacle_id=3, distance=0.45),
    TrackList: TrackList(12, 1.2, 99, (_track(7), _track(8, TrackStatus.TENTATIVE)),
                         source_tick=11, source_stamp_ns=98, source_t=1.1),
    PlanState: PlanState(tick=12, t=1.2, stamp_ns=99, case=3, most_critical_obstacle=7,
                         intermediate_target=(4.5, 5.5), waypoint_index=0, vx=1.4, vy=1.4),
}


def _plain(cls: type[Any]) -> dict[str, Any]:
    """A fresh, mutable copy of the plain data of ``cls``'s sample."""
    return copy.deepcopy(msgpack.unpackb(encode(SAMPLES[cls]), raw=False))


def _split(path: str) -> list[str | int]:
    """``"obstacles[0].x"`` -> ``["obstacles", 0, "x"]``."""
    return [int(p) if p.isdigit() else p for p in re.findall(r"[^.\[\]]+", path)]


def _parent(data: Any, path: str) -> tuple[Any, str | int]:
    parts = _split(path)
    node = data
    for part in parts[:-1]:
        node = node[part]
    return node, parts[-1]


def _set(cls: type[Any], path: str, value: Any) -> bytes:
    data = _plain(cls)
    node, last = _parent(data, path)
    node[last] = value
    return msgpack.packb(data, use_bin_type=True)


def _delete(cls: type[Any], path: str) -> bytes:
    data = _plain(cls)
    node, last = _parent(data, path)
    del node[last]
    return msgpack.packb(data, use_bin_type=True)


def _rejected(payload: bytes, cls: type[Any]) -> str:
    """Decode ``payload`` expecting a DecodeError; return its message."""
    with pytest.raises(DecodeError) as info:
        decode(payload, cls)
    return str(info.value)


# ------------------------------------------------------------------ round trips

@given(messages)
def test_round_trip_by_class(msg: Message) -> None:
    assert decode(encode(msg), type(msg)) == msg


@given(messages)
def test_round_trip_by_kind_name(msg: Message) -> None:
    assert decode(encode(msg), KIND_OF[type(msg)]) == msg


@given(messages)
def test_encoding_is_canonical(msg: Message) -> None:
    payload = encode(msg)
    assert encode(decode(payload, type(msg))) == payload


@pytest.mark.parametrize("kind", list(EventKind))
def test_every_event_kind_round_trips(kind: EventKind) -> None:
    event = WorldEvent(1, 0.1, 2, kind, obstacle_id=4, waypoint_index=2, distance=1.5)
    decoded = decode(encode(event), WorldEvent)
    assert decoded == event
    assert decoded.kind is kind


@pytest.mark.parametrize("status", list(TrackStatus))
def test_every_track_status_round_trips(status: TrackStatus) -> None:
    tl = TrackList(1, 0.1, 2, (_track(1, status),))
    decoded = decode(encode(tl), TrackList)
    assert decoded == tl
    assert decoded.tracks[0].status is status


@pytest.mark.parametrize("target", [(), (4.5, 5.5)], ids=["without", "with"])
def test_plan_state_intermediate_target_round_trips(target: tuple[float, ...]) -> None:
    plan = PlanState(tick=5, t=0.5, stamp_ns=6, case=2, intermediate_target=target)
    assert decode(encode(plan), PlanState).intermediate_target == target


def test_decoded_values_have_the_declared_types() -> None:
    truth = decode(encode(SAMPLES[WorldTruth]), WorldTruth)
    assert isinstance(truth.obstacles, tuple)
    assert type(truth.obstacles[0]) is ObstacleTruth
    assert type(truth.ugv) is VehicleState
    tl = decode(encode(SAMPLES[TrackList]), TrackList)
    assert isinstance(tl.tracks[0].covariance, tuple)
    assert type(tl.tracks[0].status) is TrackStatus


def test_an_integer_is_accepted_for_a_float_field() -> None:
    truth = decode(_set(WorldTruth, "t", 3), WorldTruth)
    assert truth.t == 3.0
    assert type(truth.t) is float


def test_numpy_scalars_encode_as_plain_numbers() -> None:
    plan = PlanState(tick=np.int64(5), t=np.float64(0.5),  # type: ignore[arg-type]
                     stamp_ns=np.int64(6), case=np.int32(2),  # type: ignore[arg-type]
                     vx=np.float32(1.5), vy=np.float64(-2.0))  # type: ignore[arg-type]
    decoded = decode(encode(plan), PlanState)
    assert decoded == PlanState(tick=5, t=0.5, stamp_ns=6, case=2, vx=1.5, vy=-2.0)
    assert type(decoded.tick) is int
    assert type(decoded.vx) is float


@pytest.mark.parametrize("wrap", [bytes, bytearray, memoryview])
def test_decode_accepts_any_bytes_like(wrap: type[Any]) -> None:
    msg = SAMPLES[PlanState]
    assert decode(wrap(encode(msg)), PlanState) == msg


def test_message_kinds_are_exactly_the_message_union() -> None:
    assert set(MESSAGE_KINDS.values()) == set(typing.get_args(Message))


def test_every_top_level_message_carries_tick_t_stamp_and_schema_version() -> None:
    for cls in MESSAGE_KINDS.values():
        names = {f.name for f in dataclasses.fields(cls)}
        assert {"tick", "t", "stamp_ns", "schema_version"} <= names, cls.__name__
        assert SAMPLES[cls].schema_version == SCHEMA_VERSION


def test_ten_thousand_obstacles_fit() -> None:
    many = tuple(ObstacleTruth(i, float(i), 1.0, 0.0, 0.0, 0.25) for i in range(MAX_ITEMS))
    truth = dataclasses.replace(SAMPLES[WorldTruth], obstacles=many)
    assert decode(encode(truth), WorldTruth) == truth


# ------------------------------------------------------------------ schema version

@pytest.mark.parametrize("cls", list(MESSAGE_KINDS.values()), ids=lambda c: c.__name__)
@pytest.mark.parametrize("version", [0, SCHEMA_VERSION + 1, 99, -1, "1"])
def test_wrong_schema_version_is_rejected(cls: type[Any], version: Any) -> None:
    with pytest.raises(SchemaVersionError) as info:
        decode(_set(cls, "schema_version", version), cls)
    assert f"{cls.__name__}.schema_version" in str(info.value)


def test_schema_version_error_is_a_protocol_error() -> None:
    assert issubclass(SchemaVersionError, DecodeError)
    assert issubclass(DecodeError, ProtocolError)


@pytest.mark.parametrize("version", [True, 1.0])
def test_schema_version_that_only_equals_one_is_still_a_type_error(version: Any) -> None:
    message = _rejected(_set(PlanState, "schema_version", version), PlanState)
    assert "PlanState.schema_version" in message


def test_missing_schema_version_is_rejected() -> None:
    message = _rejected(_delete(PlanState, "schema_version"), PlanState)
    assert "PlanState.schema_version" in message
    assert "missing" in message


# ------------------------------------------------------------------ missing / extra fields

@pytest.mark.parametrize(("cls", "path", "named"), [
    (WorldTruth, "t", "WorldTruth.t"),
    (WorldTruth, "ugv", "WorldTruth.ugv"),
    (WorldTruth, "obstacles[0].radius", "WorldTruth.obstacles[0].radius"),
    (WorldTruth, "uav.yaw", "WorldTruth.uav.yaw"),
    (WorldEvent, "kind", "WorldEvent.kind"),
    (TrackList, "tracks[1].covariance", "TrackList.tracks[1].covariance"),
    (TrackList, "tracks[0].status", "TrackList.tracks[0].status"),
    (PlanState, "intermediate_target", "PlanState.intermediate_target"),
])
def test_missing_field_is_named(cls: type[Any], path: str, named: str) -> None:
    message = _rejected(_delete(cls, path), cls)
    assert named in message
    assert "missing" in message


@pytest.mark.parametrize(("cls", "path", "named"), [
    (WorldTruth, "extra", "WorldTruth.extra"),
    (WorldTruth, "obstacles[1].z", "WorldTruth.obstacles[1].z"),
    (WorldTruth, "ugv.schema_version", "WorldTruth.ugv.schema_version"),
    (TrackList, "tracks[0].label", "TrackList.tracks[0].label"),
    (WorldEvent, "kind_", "WorldEvent.kind_"),
])
def test_extra_field_is_named(cls: type[Any], path: str, named: str) -> None:
    message = _rejected(_set(cls, path, 1), cls)
    assert named in message
    assert "unexpected" in message


def test_missing_and_extra_field_together_is_rejected() -> None:
    data = _plain(PlanState)
    data["tik"] = data.pop("tick")
    message = _rejected(msgpack.packb(data), PlanState)
    assert "PlanState.tik" in message


# ------------------------------------------------------------------ wrong types

WRONG_TYPES = [
    (WorldTruth, "t", "1.0", "str for float"),
    (WorldTruth, "t", True, "bool for float"),
    (WorldTruth, "t", None, "nil for float"),
    (WorldTruth, "tick", 1.0, "float for int"),
    (WorldTruth, "tick", True, "bool for int"),
    (WorldTruth, "stamp_ns", "5", "str for int"),
    (WorldTruth, "obstacles", {"0": 1}, "dict for array"),
    (WorldTruth, "obstacles", "ab", "str for array"),
    (WorldTruth, "obstacles", 3, "int for array"),
    (WorldTruth, "ugv", [1.0, 2.0], "array for map"),
    (WorldTruth, "ugv", None, "nil for map"),
    (WorldTruth, "obstacles[0]", [0, 1.0], "array for nested map"),
    (WorldTruth, "obstacles[0].x", "3.0", "nested str for float"),
    (WorldTruth, "obstacles[1].id", 1.5, "nested float for int"),
    (WorldTruth, "uav.yaw", [0.3], "nested array for float"),
    (WorldEvent, "kind", 1, "int for enum"),
    (WorldEvent, "kind", b"collision", "bin for enum"),
    (TrackList, "tracks[0].covariance", {"a": 1.0}, "dict for covariance"),
    (TrackList, "tracks[0].covariance[3]", "x", "str in covariance"),
    (TrackList, "tracks[1].status", True, "bool for enum"),
    (TrackList, "tracks[0].hits", 2.0, "nested float for int"),
    (PlanState, "intermediate_target", 4.5, "float for array"),
    (PlanState, "intermediate_target[0]", "4.5", "str in array"),
    (PlanState, "case", False, "bool for int"),
]


@pytest.mark.parametrize(("cls", "path", "value", "why"), WRONG_TYPES,
                         ids=[f"{c.__name__}.{p}:{w}" for c, p, _, w in WRONG_TYPES])
def test_wrong_type_is_named(cls: type[Any], path: str, value: Any, why: str) -> None:
    message = _rejected(_set(cls, path, value), cls)
    assert f"{cls.__name__}.{path}" in message, why


# ------------------------------------------------------------------ non-finite floats

NON_FINITE_PATHS = [
    (WorldTruth, "t"),
    (WorldTruth, "obstacles[0].x"),
    (WorldTruth, "obstacles[1].radius"),
    (WorldTruth, "ugv.vx"),
    (WorldTruth, "uav.yaw"),
    (WorldEvent, "distance"),
    (TrackList, "t"),
    (TrackList, "tracks[0].covariance[5]"),
    (TrackList, "tracks[1].covariance[15]"),
    (TrackList, "tracks[0].vy"),
    (PlanState, "intermediate_target[1]"),
    (PlanState, "vx"),
]


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize(("cls", "path"), NON_FINITE_PATHS,
                         ids=[f"{c.__name__}.{p}" for c, p in NON_FINITE_PATHS])
def test_non_finite_float_is_named(cls: type[Any], path: str, value: float) -> None:
    message = _rejected(_set(cls, path, value), cls)
    assert f"{cls.__name__}.{path}" in message
    assert "finite" in message


# ------------------------------------------------------------------ enums, covariance

@pytest.mark.parametrize(("cls", "path", "value"), [
    (WorldEvent, "kind", "explosion"),
    (WorldEvent, "kind", "COLLISION"),
    (WorldEvent, "kind", ""),
    (TrackList, "tracks[0].status", "lost"),
    (TrackList, "tracks[1].status", "Confirmed"),
])
def test_unknown_enum_value_is_named(cls: type[Any], path: str, value: str) -> None:
    message = _rejected(_set(cls, path, value), cls)
    assert f"{cls.__name__}.{path}" in message
    assert repr(value) in message


@pytest.mark.parametrize("length", [0, 4, 15, 17, 32])
def test_covariance_must_hold_sixteen_values(length: int) -> None:
    message = _rejected(_set(TrackList, "tracks[1].covariance", [0.0] * length), TrackList)
    assert "TrackList.tracks[1].covariance" in message
    assert str(length) in message


# ------------------------------------------------------------------ sizes

def test_array_over_max_items_is_rejected() -> None:
    obstacle = _plain(WorldTruth)["obstacles"][0]
    _rejected(_set(WorldTruth, "obstacles", [obstacle] * (MAX_ITEMS + 1)), WorldTruth)


@pytest.mark.parametrize(("cls", "path"), [
    (TrackList, "tracks[0].covariance"),
    (PlanState, "intermediate_target"),
])
def test_float_array_over_max_items_is_rejected(cls: type[Any], path: str) -> None:
    _rejected(_set(cls, path, [0.0] * (MAX_ITEMS + 1)), cls)


def test_map_over_max_items_is_rejected() -> None:
    data = _plain(PlanState)
    data.update({f"k{i}": 0 for i in range(MAX_ITEMS + 1)})
    _rejected(msgpack.packb(data), PlanState)


def test_array_over_max_items_error_names_the_field() -> None:
    """An array over MAX_ITEMS is rejected by the field check, which names the field.

    msgpack's own ``max_array_len`` is not the limit: it would fire first with "not valid
    msgpack: 10001 exceeds max_array_len" and no field name.
    """
    obstacle = _plain(WorldTruth)["obstacles"][0]
    message = _rejected(_set(WorldTruth, "obstacles", [obstacle] * (MAX_ITEMS + 1)), WorldTruth)
    assert "WorldTruth.obstacles" in message


def test_payload_over_max_bytes_is_rejected_before_unpacking() -> None:
    message = _rejected(b"\xc0" * (MAX_PAYLOAD_BYTES + 1), WorldTruth)
    assert "exceeds" in message
    assert str(MAX_PAYLOAD_BYTES) in message


def test_encode_refuses_a_payload_over_max_bytes() -> None:
    many = tuple(ObstacleTruth(i, 1.5, 2.5, 0.5, 0.5, 0.25) for i in range(70_000))
    truth = dataclasses.replace(SAMPLES[WorldTruth], obstacles=many)
    with pytest.raises(ProtocolError, match="exceeds"):
        encode(truth)


@pytest.mark.parametrize("value", [3, None, "x", WorldTruth])
def test_encode_refuses_what_is_not_a_message(value: Any) -> None:
    with pytest.raises(ProtocolError):
        encode(value)


# ------------------------------------------------------------------ not msgpack / not a map

@pytest.mark.parametrize("payload", [
    b"",
    b"\xc1",                                   # the one byte msgpack never uses
    encode(SAMPLES[PlanState])[:-1],           # truncated
    encode(SAMPLES[PlanState]) + b"\x00",      # trailing data
    b"\xdd\xff\xff\xff\xff",                   # array32 header claiming 4G items
    b"\x91" * 100_000 + b"\xc0",               # nesting deeper than the unpacker allows
    msgpack.packb({1: 2}),                     # non-string map key
    msgpack.packb({"tick": {1.5: 2}}),         # non-string nested map key
], ids=["empty", "c1", "truncated", "trailing", "huge-array", "deep", "int-key", "float-key"])
def test_not_msgpack_is_rejected(payload: bytes) -> None:
    with pytest.raises(DecodeError):
        decode(payload, PlanState)


@pytest.mark.parametrize("value", [[1, 2], 1, "plan", None, 1.5, b"\x80", True])
def test_top_level_not_a_map_is_rejected(value: Any) -> None:
    message = _rejected(msgpack.packb(value, use_bin_type=True), PlanState)
    assert "PlanState" in message
    assert "map" in message


def test_ext_type_is_rejected() -> None:
    message = _rejected(_set(PlanState, "t", msgpack.ExtType(5, b"abc")), PlanState)
    assert "PlanState.t" in message


# ------------------------------------------------------ fuzz: ProtocolError or a message

plain_values = st.recursive(
    st.none() | st.booleans() | int64 | st.floats() | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda children: st.lists(children, max_size=4)
    | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=12)


def _decodes_or_protocol_error(payload: bytes, cls: type[Any]) -> None:
    try:
        result = decode(payload, cls)
    except ProtocolError:
        return
    assert type(result) is cls


@given(st.binary(max_size=300), st.sampled_from(sorted(MESSAGE_KINDS)))
def test_random_bytes_decode_or_raise_protocol_error(payload: bytes, kind: str) -> None:
    _decodes_or_protocol_error(payload, MESSAGE_KINDS[kind])


@given(plain_values, st.sampled_from(sorted(MESSAGE_KINDS)))
def test_random_msgpack_objects_decode_or_raise_protocol_error(value: Any, kind: str) -> None:
    _decodes_or_protocol_error(msgpack.packb(value, use_bin_type=True), MESSAGE_KINDS[kind])


def _paths(value: Any, prefix: str = "") -> list[str]:
    """Every dotted path to a node of plain data (maps and arrays both)."""
    found: list[str] = []
    children: list[tuple[str, Any]] = []
    if isinstance(value, dict):
        children = [(f"{prefix}.{k}" if prefix else k, v) for k, v in value.items()]
    elif isinstance(value, list):
        children = [(f"{prefix}[{i}]", v) for i, v in enumerate(value)]
    for path, child in children:
        found.append(path)
        found.extend(_paths(child, path))
    return found


@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(messages, st.data())
def test_one_mutated_field_decodes_or_raises_protocol_error(msg: Message, data: Any) -> None:
    plain = msgpack.unpackb(encode(msg), raw=False)
    path = data.draw(st.sampled_from(_paths(plain)))
    node, last = _parent(plain, path)
    if data.draw(st.booleans()):
        del node[last]
    else:
        node[last] = data.draw(plain_values)
    _decodes_or_protocol_error(msgpack.packb(plain, use_bin_type=True), type(msg))


@given(messages, st.data())
def test_truncated_encoding_is_rejected(msg: Message, data: Any) -> None:
    payload = encode(msg)
    cut = data.draw(st.integers(min_value=0, max_value=len(payload) - 1))
    with pytest.raises(DecodeError):
        decode(payload[:cut], type(msg))


def test_track_measurement_is_empty_or_a_point() -> None:
    track = Track(1, 1.0, 2.0, 0.0, 0.0, (0.0,) * 16, 0.25, measurement=(1.1, 2.1))
    tracks = TrackList(3, 0.3, 0, (track,))
    assert decode(encode(tracks), TrackList) == tracks
    bad = TrackList(3, 0.3, 0, (Track(1, 1.0, 2.0, 0.0, 0.0, (0.0,) * 16, 0.25,
                                      measurement=(1.0,)),))
    with pytest.raises(ProtocolError, match=r"tracks\[0\]\.measurement"):
        decode(encode(bad), TrackList)


# ------------------------------------------------------------------ generated fast paths

@given(messages)
def test_encoding_is_what_msgpack_makes_of_the_fields(msg: Message) -> None:
    """The generated encoder writes the bytes msgpack writes through the ``_plain`` hook."""
    from protocol.codec import _plain as plain_hook

    assert encode(msg) == msgpack.packb(msg, default=plain_hook, use_bin_type=True)


@given(messages)
def test_fast_decoder_builds_what_the_full_checker_builds(msg: Message) -> None:
    from protocol.codec import _Doubt, _fast, checker

    raw = msgpack.unpackb(encode(msg), raw=False)
    full = checker(type(msg))(raw, "")
    try:
        fast = _fast(type(msg))(raw)
    except _Doubt:  # only finite floats whose sum overflows are declined
        assert decode(encode(msg), type(msg)) == msg
        return
    assert fast == full
    assert [type(getattr(fast, f.name)) for f in dataclasses.fields(fast)] == [
        type(getattr(full, f.name)) for f in dataclasses.fields(full)]


def test_fast_decoder_sends_a_float_overflow_to_the_full_checker() -> None:
    """Finite floats whose sum overflows are still accepted (by the full checker)."""
    state = VehicleState(1e308, 1e308)
    assert decode(encode(state), VehicleState) == state


def test_builder_makes_what_the_constructor_makes() -> None:
    from protocol.codec import builder

    values = (4, 1.0, 2.0, 0.5, -0.5, (0.0,) * 16, 0.25, TrackStatus.TENTATIVE, 2, 3, (1.0, 2.0))
    assert builder(Track)(*values) == Track(*values)
    built = builder(TrackList)(7, 0.7, 5, (), 7, 0, math.nan, SCHEMA_VERSION, False)
    assert built == TrackList(7, 0.7, 5, (), 7, 0)
    assert built.source_t == 0.7  # __post_init__ ran


def test_track_list_blind_round_trips_and_an_older_payload_decodes_as_seen() -> None:
    blind = TrackList(tick=0, t=0.0, stamp_ns=0, tracks=(), blind=True)
    assert decode(encode(blind), TrackList).blind
    older = msgpack.unpackb(encode(TrackList(tick=1, t=0.1, stamp_ns=0, tracks=())))
    del older["blind"]
    assert decode(msgpack.packb(older), TrackList).blind is False
    older["blind"] = 1
    with pytest.raises(DecodeError, match=r"TrackList\.blind: expected true or false"):
        decode(msgpack.packb(older), TrackList)
