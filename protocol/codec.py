"""MessagePack codec for the message dataclasses, strict on decode.

A payload is a msgpack map of field name -> value (nested messages are maps, enums are
their string values, tuples are arrays). Decoding checks everything a peer could get
wrong: schema version, missing or extra fields, types, non-finite floats, array lengths
and the payload size. Every rejection is a :class:`~protocol.errors.DecodeError` (a
:class:`~protocol.errors.ProtocolError`) whose message names the field and the reason.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable
from enum import StrEnum
from functools import cache
from typing import Any, TypeVar

import msgpack

from protocol.errors import DecodeError, ProtocolError, SchemaVersionError
from protocol.messages import SCHEMA_VERSION, PlanState, Track, TrackList, WorldEvent, WorldTruth

__all__ = ["MAX_ITEMS", "MAX_PAYLOAD_BYTES", "MESSAGE_KINDS", "decode", "encode"]

MAX_PAYLOAD_BYTES = 4 * 1024 * 1024
"""Largest payload accepted (bytes): 10,000 obstacles fit with room to spare."""
MAX_ITEMS = 10_000
"""Largest array accepted in any field."""
COVARIANCE_LENGTH = 16

MESSAGE_KINDS: dict[str, type[Any]] = {
    "world_truth": WorldTruth,
    "world_event": WorldEvent,
    "track_list": TrackList,
    "plan_state": PlanState,
}
"""Top-level message classes by name (recorders use the names)."""

M = TypeVar("M")
Check = Callable[[Any, str], Any]


def encode(msg: Any) -> bytes:
    """Pack a message dataclass into msgpack bytes."""
    if not dataclasses.is_dataclass(msg) or isinstance(msg, type):
        raise ProtocolError(f"encode: expected a message dataclass, got {type(msg).__name__}")
    try:
        packed: bytes = msgpack.packb(_plain(msg), use_bin_type=True)
    except (OverflowError, TypeError, ValueError) as exc:
        raise ProtocolError(f"{type(msg).__name__}: cannot encode: {exc}") from None
    if len(packed) > MAX_PAYLOAD_BYTES:
        raise ProtocolError(f"{type(msg).__name__}: payload of {len(packed)} bytes exceeds "
                            f"{MAX_PAYLOAD_BYTES}")
    return packed


def decode(data: bytes | bytearray | memoryview, kind: type[M] | str) -> M:
    """Unpack and validate ``data`` as message class ``kind`` (or its name)."""
    if isinstance(kind, str) and kind not in MESSAGE_KINDS:
        raise ProtocolError(f"kind: {kind!r} is not one of {sorted(MESSAGE_KINDS)}")
    cls: type[M] = MESSAGE_KINDS[kind] if isinstance(kind, str) else kind
    name = cls.__name__
    if len(data) > MAX_PAYLOAD_BYTES:
        raise DecodeError(f"{name}: payload of {len(data)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    try:
        raw = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True,
                              max_array_len=MAX_PAYLOAD_BYTES,
                              max_map_len=MAX_PAYLOAD_BYTES)
    except (ValueError, msgpack.UnpackException, TypeError) as exc:
        raise DecodeError(f"{name}: not valid msgpack: {exc}") from None
    if isinstance(raw, dict) and "schema_version" in raw:
        version = raw["schema_version"]
        if version != SCHEMA_VERSION:
            raise SchemaVersionError(f"{name}.schema_version: {version!r} is not supported "
                                     f"(this build speaks {SCHEMA_VERSION})")
    result: M = _checker(typing.cast(Any, cls))(raw, name)
    return result


def _plain(value: Any) -> Any:
    if isinstance(value, StrEnum):
        return value.value
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, float):
        return float(value)  # numpy float64 -> float
    if isinstance(value, int) and not isinstance(value, bool):
        return int(value)
    if hasattr(value, "item"):  # numpy scalars of other widths
        return value.item()
    return value


@cache
def _checker(hint: Any) -> Check:
    """Build (once per type) a function that validates plain data against ``hint``."""
    if dataclasses.is_dataclass(hint):
        return _dataclass_checker(typing.cast(type[Any], hint))
    origin = typing.get_origin(hint)
    if origin is tuple:
        return _tuple_checker(hint)
    if isinstance(hint, type) and issubclass(hint, StrEnum):
        return _enum_checker(hint)
    if hint is float:
        return _check_float
    if hint is int:
        return _check_int
    if hint is str:
        return _check_str
    raise TypeError(f"no decoder for type {hint!r}")  # a programming error, not bad input


def _check_float(value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, float | int):
        raise DecodeError(f"{path}: expected a float, got {type(value).__name__}")
    if not math.isfinite(value):
        raise DecodeError(f"{path}: {value!r} is not finite")
    return float(value)


def _check_int(value: Any, path: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise DecodeError(f"{path}: expected an integer, got {type(value).__name__}")
    return value


def _check_str(value: Any, path: str) -> str:
    if not isinstance(value, str):
        raise DecodeError(f"{path}: expected a string, got {type(value).__name__}")
    return value


def _enum_checker(enum: type[StrEnum]) -> Check:
    allowed = {e.value: e for e in enum}

    def check(value: Any, path: str) -> StrEnum:
        if not isinstance(value, str) or value not in allowed:
            raise DecodeError(f"{path}: {value!r} is not one of {sorted(allowed)}")
        return allowed[value]
    return check


def _tuple_checker(hint: Any) -> Check:
    args = typing.get_args(hint)
    if len(args) != 2 or args[1] is not Ellipsis:
        raise TypeError(f"only tuple[X, ...] fields are supported, got {hint!r}")
    item = _checker(args[0])

    def check(value: Any, path: str) -> tuple[Any, ...]:
        if not isinstance(value, list | tuple):
            raise DecodeError(f"{path}: expected an array, got {type(value).__name__}")
        if len(value) > MAX_ITEMS:
            raise DecodeError(f"{path}: {len(value)} items exceed the bound of {MAX_ITEMS}")
        return tuple(item(v, f"{path}[{i}]") for i, v in enumerate(value))
    return check


def _dataclass_checker(cls: type[Any]) -> Check:
    hints = typing.get_type_hints(cls)
    fields = [(f.name, _checker(hints[f.name])) for f in dataclasses.fields(cls)]
    names = {name for name, _ in fields}

    def check(value: Any, path: str) -> Any:
        if not isinstance(value, dict):
            raise DecodeError(f"{path}: expected a map, got {type(value).__name__}")
        if len(value) != len(fields) or not names.issuperset(value):
            _explain_fields(value, names, path)
        obj = cls(**{name: fn(value[name], f"{path}.{name}") for name, fn in fields})
        if cls is Track and len(obj.covariance) != COVARIANCE_LENGTH:
            raise DecodeError(f"{path}.covariance: expected {COVARIANCE_LENGTH} values "
                              f"(4x4 row-major), got {len(obj.covariance)}")
        return obj
    return check


def _explain_fields(value: dict[Any, Any], names: set[str], path: str) -> None:
    extra = sorted(map(str, set(value) - names))
    if extra:
        raise DecodeError(f"{path}.{extra[0]}: unexpected field")
    missing = sorted(names - set(value))
    raise DecodeError(f"{path}.{missing[0]}: missing field")
