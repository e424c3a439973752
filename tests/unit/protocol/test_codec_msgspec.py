"""Golden bytes: the msgspec route packs msgpack's bytes and decodes msgpack's objects.

msgpack (the ``protocol.codec`` route with the hot classes switched off) is the
reference: same bytes out, equal objects in, and whatever the fast route declines gets
the reference's clear error.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import protocol.codec as codec
from protocol.codec import MAX_ITEMS, decode, encode
from protocol.codec_msgspec import MAX_ITEMS as FAST_MAX_ITEMS
from protocol.codec_msgspec import decode_hot, encode_hot
from protocol.errors import DecodeError, ProtocolError
from protocol.messages import (
    ObstacleTruth,
    Track,
    TrackList,
    TrackStatus,
    VehicleState,
    WorldTruth,
)

reals = st.floats(-1e300, 1e300)  # a sum of finite values may overflow: the reference decides
ints = st.integers(-(2 ** 63), 2 ** 63 - 1)
states = st.builds(VehicleState, reals, reals, reals, reals, reals, reals, reals)
obstacles = st.builds(ObstacleTruth, ints, reals, reals, reals, reals, reals)
truths = st.builds(WorldTruth, ints, reals, ints, st.lists(obstacles, max_size=12).map(tuple),
                   states, states, ints)
tracks = st.builds(Track, ints, reals, reals, reals, reals,
                   st.lists(reals, min_size=16, max_size=16).map(tuple), reals,
                   st.sampled_from(TrackStatus), ints, ints,
                   st.one_of(st.just(()), st.tuples(reals, reals)))
track_lists = st.builds(TrackList, ints, reals, ints, st.lists(tracks, max_size=8).map(tuple),
                        ints, ints, reals, st.just(1), st.booleans())
messages = st.one_of(truths, track_lists)


def reference_bytes(msg: Any) -> bytes:
    return codec._packb(codec._plain_of(type(msg))(msg))


def reference_decode(data: bytes, cls: type[Any]) -> Any:
    """protocol.codec.decode with the msgspec route off."""
    hot, codec.HOT = codec.HOT, frozenset()
    try:
        return decode(data, cls)
    finally:
        codec.HOT = hot


def outcome(fn: Any) -> Any:
    try:
        return fn()
    except ProtocolError as exc:
        return (type(exc), str(exc))


@settings(max_examples=300, deadline=None)
@given(messages)
def test_encode_gives_msgpack_bytes_and_decode_gives_msgpack_objects(msg: Any) -> None:
    golden = reference_bytes(msg)
    assert encode_hot(msg) == golden
    assert encode(msg) == golden
    fast = decode_hot(golden, type(msg))
    assert fast is not None  # the route is taken for what the encoder makes
    assert fast == reference_decode(golden, type(msg)) == msg
    assert [type(t.status) for t in getattr(fast, "tracks", ())] == [
        TrackStatus] * len(getattr(fast, "tracks", ()))


def test_numpy_scalars_pack_as_msgpack_packs_them() -> None:
    msg = WorldTruth(np.int64(3), np.float64(0.1), 5, (ObstacleTruth(1, np.float32(1.5), 2.0,
                     0.0, 0.0, 0.2),), VehicleState(1.0, 2.0), VehicleState(3.0, 4.0))
    assert encode(msg) == reference_bytes(msg)


def test_ints_where_floats_belong_decode_as_floats_through_the_reference() -> None:
    msg = WorldTruth(1, 0, 5, (), VehicleState(1, 2), VehicleState(3, 4))  # type: ignore[arg-type]
    data = encode(msg)
    assert decode_hot(data, WorldTruth) is None  # not the canonical float64
    got = decode(data, WorldTruth)
    assert got == reference_decode(data, WorldTruth)
    assert type(got.ugv.x) is float


def _good() -> dict[str, Any]:
    cov = [float(i) for i in range(16)]
    track = {"id": 1, "x": 1.0, "y": 2.0, "vx": 0.0, "vy": 0.0, "covariance": cov,
             "radius": 0.3, "status": "confirmed", "hits": 1, "age": 1,
             "measurement": [1.0, 2.0]}
    return {"tick": 1, "t": 0.1, "stamp_ns": 5, "tracks": [track], "source_tick": 0,
            "source_stamp_ns": 0, "source_t": 0.1, "schema_version": 1, "blind": False}


def _malformed() -> Iterator[tuple[str, dict[str, Any], str]]:
    def edit(path: str, value: Any, why: str) -> tuple[str, dict[str, Any], str]:
        raw = _good()
        keys = path.split(".")
        target: Any = raw
        for k in keys[:-1]:
            target = target[int(k)] if k.isdigit() else target[k]
        if value is KeyError:
            del target[keys[-1]]
        else:
            target[keys[-1]] = value
        return path, raw, why
    yield edit("t", math.nan, "TrackList.t: nan is not finite")
    yield edit("source_t", math.inf, "TrackList.source_t: inf is not finite")
    yield edit("tracks.0.x", -math.inf, "TrackList.tracks[0].x: -inf is not finite")
    yield edit("tracks.0.covariance", [0.0] * 15, "TrackList.tracks[0].covariance: expected 16")
    yield edit("tracks.0.covariance", [0.0] * 15 + [math.nan], "covariance[15]: nan")
    yield edit("tracks.0.measurement", [1.0], "TrackList.tracks[0].measurement: expected ()")
    yield edit("tracks.0.status", "lost", "TrackList.tracks[0].status: 'lost' is not one")
    yield edit("tracks.0.hits", True, "TrackList.tracks[0].hits: expected an integer")
    yield edit("tracks.0.extra", 1, "TrackList.tracks[0].extra: unexpected field")
    yield edit("tracks.0.radius", KeyError, "TrackList.tracks[0].radius: missing field")
    yield edit("stamp_ns", KeyError, "TrackList.stamp_ns: missing field")
    yield edit("extra", 1, "TrackList.extra: unexpected field")
    yield edit("schema_version", 2, "TrackList.schema_version: 2 is not supported")
    yield edit("tracks", [], "")  # valid: equal to the reference
    yield edit("blind", KeyError, "")  # an older payload: valid, blind = False


@pytest.mark.parametrize(("path", "raw", "why"), list(_malformed()),
                         ids=[p + ":" + w[:12] for p, _, w in _malformed()])
def test_malformed_input_gets_the_codecs_clear_error(path: str, raw: dict[str, Any],
                                                     why: str) -> None:
    data = msgpack.packb(raw, use_bin_type=True)
    assert decode_hot(data, TrackList) is None or not why
    got, ref = outcome(lambda: decode(data, TrackList)), outcome(
        lambda: reference_decode(data, TrackList))
    assert got == ref
    if why:
        assert isinstance(got, tuple)
        assert issubclass(got[0], DecodeError)
        assert why in got[1]


@settings(max_examples=300, deadline=None)
@given(messages, st.data())
def test_damaged_payloads_decode_or_fail_exactly_as_the_reference(msg: Any, data: Any) -> None:
    golden = bytearray(reference_bytes(msg))
    for _ in range(data.draw(st.integers(1, 3))):
        at = data.draw(st.integers(0, len(golden) - 1))
        golden[at] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        golden = golden[:data.draw(st.integers(0, len(golden)))]
    damaged = bytes(golden)
    assert outcome(lambda: decode(damaged, type(msg))) == outcome(
        lambda: reference_decode(damaged, type(msg)))


def test_the_bounds_match_the_codecs() -> None:
    assert FAST_MAX_ITEMS == MAX_ITEMS


def test_finite_values_whose_sum_overflows_are_left_to_the_reference() -> None:
    msg = WorldTruth(1, 0.1, 5, (), VehicleState(1e308, 1e308), VehicleState(3.0, 4.0))
    data = encode(msg)
    assert decode_hot(data, WorldTruth) is None
    assert decode(data, WorldTruth) == msg
