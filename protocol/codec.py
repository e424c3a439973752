"""MessagePack codec for the message dataclasses, strict on decode.

A payload is a msgpack map of field name -> value (nested messages are maps, enums are
their string values, tuples are arrays). Decoding checks everything a peer could get
wrong: schema version, missing or extra fields, types, non-finite floats, array lengths
and the payload size. A field added after recordings were made (metadata
``protocol.messages.ADDED_LATER``) may be absent: it decodes to its default, so an older
recording still replays. Every rejection is a :class:`~protocol.errors.DecodeError` (a
:class:`~protocol.errors.ProtocolError`) whose message names the field and the reason.

Truth and track lists, every frame's payloads, first take msgspec
(:mod:`protocol.codec_msgspec`: C encode to the same bytes, C decode straight into the
message classes, exact data only); anything it declines comes here, to the msgpack
route, which stays the reference the tests hold it to.

Speed (benchmarks/codec_speed.py): encoding lets msgpack's C packer walk the message and
calls back only for dataclasses and numpy scalars. Decoding first tries a fast path that
accepts only exact, well-formed data (``type(v) is float`` and finite, exact key sets, ...)
and builds no field paths; on any doubt it reruns the full checker, which accepts or
rejects with the field's name. The fast path accepts a subset of what the checker accepts
and builds the same objects, so behaviour is the checker's.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable
from enum import StrEnum
from functools import cache
from operator import attrgetter
from typing import Any, TypeVar

import msgpack

from protocol.codec_msgspec import HOT, decode_hot, encode_hot
from protocol.errors import DecodeError, ProtocolError, SchemaVersionError
from protocol.messages import SCHEMA_VERSION, PlanState, Track, TrackList, WorldEvent, WorldTruth

__all__ = ["MAX_ITEMS", "MAX_PAYLOAD_BYTES", "MESSAGE_KINDS", "builder", "decode", "encode"]

MAX_PAYLOAD_BYTES = 4 * 1024 * 1024
"""Largest payload accepted (bytes): 10,000 obstacles fit with room to spare."""
MAX_ITEMS = 10_000
"""Largest array accepted in any field."""
COVARIANCE_LENGTH = 16
_ADDED_FIELDS = frozenset({"blind"})
"""Fields added to a message after its schema version shipped: a payload from an older
build lacks them and decodes with their default."""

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
    packed = encode_hot(msg) if type(msg) in HOT else None
    if packed is None:
        try:
            packed = _packb(_plain_of(type(msg))(msg))
        except (AttributeError, OverflowError, TypeError, ValueError) as exc:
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
    if cls in HOT:
        hot: M | None = decode_hot(bytes(data), cls)
        if hot is not None:
            return hot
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
    hint = typing.cast(Any, cls)
    try:
        fast: M = _fast(hint)(raw)
    except _Doubt:
        slow: M = checker(hint)(raw, name)
        return slow
    return fast


def _plain(value: Any) -> Any:
    """msgpack's ``default`` hook: called only for what it cannot pack natively.

    Floats (numpy float64 too), ints, strings (StrEnum too), tuples and lists it packs
    itself; a dataclass becomes a map of its fields in declaration order.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        names = _field_names(type(value))
        return dict(zip(names, attrgetter(*names)(value), strict=True))
    if hasattr(value, "item"):  # numpy scalars that are not float64
        return value.item()
    raise TypeError(f"cannot serialize {type(value).__name__}")


@cache
def _field_names(cls: type[Any]) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def _packb(value: Any) -> bytes:
    """``msgpack.packb`` with :func:`_plain` for whatever is not plain yet."""
    packed: bytes = msgpack.packb(value, default=_plain, use_bin_type=True)
    return packed


@cache
def _plain_of(cls: type[Any]) -> Callable[[Any], dict[str, Any]]:
    """A function: message -> the map of its fields, nested messages as maps too.

    Generated once per class (one dict display, no per-field calls): msgpack packs the
    result natively, as it would call :func:`_plain` for each dataclass otherwise. Any
    other value it cannot pack (a numpy scalar) still goes through :func:`_plain`.
    """
    try:
        hints = typing.get_type_hints(cls)
    except (NameError, TypeError):  # not one of ours: msgpack asks _plain field by field
        return _plain
    env: dict[str, Any] = {}
    items = []
    for i, f in enumerate(dataclasses.fields(cls)):
        hint, value = hints.get(f.name), f"o.{f.name}"
        args = typing.get_args(hint)
        if dataclasses.is_dataclass(hint):
            env[f"p{i}"] = _plain_of(typing.cast(Any, hint))
            value = f"p{i}({value})"
        elif typing.get_origin(hint) is tuple and args and dataclasses.is_dataclass(args[0]):
            env[f"p{i}"] = _plain_of(typing.cast(Any, args[0]))
            value = f"list(map(p{i}, {value}))"
        items.append(f"{f.name!r}: {value}")
    exec("def plain(o):\n    return {" + ", ".join(items) + "}", env)  # noqa: S102
    plain: Callable[[Any], dict[str, Any]] = env["plain"]
    return plain


@cache
def builder(cls: type[M]) -> Callable[..., M]:
    """A positional constructor of message class ``cls`` for values known to be right.

    It fills the frozen object through its slots' setters, then runs ``__post_init__``,
    as the class's ``__init__`` does, without its per-field ``object.__setattr__``
    (~2x faster for a Track): for producers that build many messages a frame (the
    ideal observer builds one Track per obstacle). It checks nothing, and every field
    must be given.
    """
    names = [f.name for f in dataclasses.fields(typing.cast(Any, cls))]
    env: dict[str, Any] = {"new": object.__new__, "cls": cls}
    code = [f"def make({', '.join(names)}):", "    obj = new(cls)"]
    for name in names:
        env[f"set_{name}"] = getattr(cls, name).__set__
        code.append(f"    set_{name}(obj, {name})")
    if hasattr(cls, "__post_init__"):
        code.append("    obj.__post_init__()")
    code.append("    return obj")
    exec("\n".join(code), env)  # noqa: S102
    make: Callable[..., M] = env["make"]
    return make


class _Doubt(Exception):
    """The fast path declined a value; the full checker decides and names the field."""


Fast = Callable[[Any], Any]


@cache
def _fast(hint: Any) -> Fast:
    """Like :func:`checker`, but for exact data only, raising :class:`_Doubt` otherwise."""
    if dataclasses.is_dataclass(hint):
        return _fast_dataclass(typing.cast(type[Any], hint))
    if typing.get_origin(hint) is tuple:
        item = typing.get_args(hint)[0]
        return _fast_floats if item is float else _fast_tuple(_fast(item))
    if isinstance(hint, type) and issubclass(hint, StrEnum):
        return _fast_enum(hint)
    if hint is float:
        return _fast_float
    if hint in (int, str, bool, bytes):
        return _fast_exact(hint)
    raise TypeError(f"no decoder for type {hint!r}")


def _fast_float(value: Any) -> float:
    if type(value) is float and math.isfinite(value):
        return value
    if type(value) is int:
        return float(value)
    raise _Doubt


def _fast_floats(value: Any) -> tuple[float, ...]:
    """An array of floats, checked in C: all exactly float, and their sum finite.

    A NaN or an infinity makes the sum non-finite; so can an overflow of finite values,
    which only sends the value to the full checker.
    """
    if (type(value) is not list or len(value) > MAX_ITEMS
            or not set(map(type, value)) <= {float} or not math.isfinite(sum(value))):
        raise _Doubt
    return tuple(value)


def _fast_exact(kind: type[Any]) -> Fast:
    def check(value: Any) -> Any:
        if type(value) is not kind:
            raise _Doubt
        return value
    return check


def _fast_enum(enum: type[StrEnum]) -> Fast:
    allowed = {e.value: e for e in enum}

    def check(value: Any) -> StrEnum:
        if type(value) is not str or value not in allowed:
            raise _Doubt
        return allowed[value]
    return check


def _fast_tuple(item: Fast) -> Fast:
    def check(value: Any) -> tuple[Any, ...]:
        if type(value) is not list or len(value) > MAX_ITEMS:
            raise _Doubt
        return tuple(map(item, value))
    return check


def _fast_dataclass(cls: type[Any]) -> Fast:
    """The fast decoder of one message class, generated once as straight-line code.

    It reads every field of an exact map, checks each value's exact type (an int where a
    float belongs becomes a float), all floats of the message at once as finite (their
    sum; an overflow of finite values only sends the map to the full checker), and
    builds the frozen object with its slots' setters, then ``__post_init__``: what the
    class's own ``__init__`` does, without its per-field ``object.__setattr__``.
    """
    hints = typing.get_type_hints(cls)
    fields = dataclasses.fields(cls)
    if len(fields) < 2 or not all(f.init for f in fields):
        raise TypeError(f"{cls.__name__}: the fast decoder needs >= 2 init fields")
    env: dict[str, Any] = {"_Doubt": _Doubt, "isfinite": math.isfinite, "MAX": MAX_ITEMS,
                           "new": object.__new__, "cls": cls, "floats": _fast_floats,
                           "COV": COVARIANCE_LENGTH}
    code = ["def check(value):",
            f"    if type(value) is not dict or len(value) != {len(fields)}:",
            "        raise _Doubt",
            "    try:",
            *(f"        v{i} = value[{f.name!r}]" for i, f in enumerate(fields)),
            "    except KeyError:",  # with len == count, every field present: no extras
            "        raise _Doubt from None"]
    finite = []
    for i, f in enumerate(fields):
        code += _fast_field(hints[f.name], f"v{i}", i, env)
        if hints[f.name] is float:
            finite.append(f"v{i}")
    if finite:
        code += [f"    if not isfinite({' + '.join(finite)}):", "        raise _Doubt"]
    if cls is Track:  # the array lengths of _check_track
        at = {f.name: f"v{i}" for i, f in enumerate(fields)}
        code += [f"    if len({at['covariance']}) != COV or len({at['measurement']}) not in "
                 "(0, 2):", "        raise _Doubt"]
    code.append("    obj = new(cls)")
    for i, f in enumerate(fields):
        env[f"set{i}"] = getattr(cls, f.name).__set__
        code.append(f"    set{i}(obj, v{i})")
    if hasattr(cls, "__post_init__"):
        code.append("    obj.__post_init__()")
    code.append("    return obj")
    exec("\n".join(code), env)  # noqa: S102
    check: Fast = env["check"]
    return check


def _fast_field(hint: Any, v: str, i: int, env: dict[str, Any]) -> list[str]:
    """The lines of :func:`_fast_dataclass` that check (and convert) field value ``v``."""
    if hint is float:
        return [f"    if type({v}) is not float:", f"        if type({v}) is not int:",
                "            raise _Doubt", f"        {v} = float({v})"]
    if hint in (int, str, bool, bytes):
        return [f"    if type({v}) is not {hint.__name__}:", "        raise _Doubt"]
    if isinstance(hint, type) and issubclass(hint, StrEnum):
        env[f"enum{i}"] = {e.value: e for e in hint}
        return [f"    {v} = enum{i}.get({v}) if type({v}) is str else None",
                f"    if {v} is None:", "        raise _Doubt"]
    if typing.get_origin(hint) is tuple:
        item = typing.get_args(hint)[0]
        if item is float:
            return [f"    {v} = floats({v})"]
        env[f"sub{i}"] = _fast(item)
        return [f"    if type({v}) is not list or len({v}) > MAX:", "        raise _Doubt",
                f"    {v} = tuple(map(sub{i}, {v}))"]
    if dataclasses.is_dataclass(hint):
        env[f"sub{i}"] = _fast(typing.cast(Any, hint))
        return [f"    {v} = sub{i}({v})"]
    raise TypeError(f"no decoder for type {hint!r}")


@cache
def checker(hint: Any) -> Check:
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
    if hint is bool:
        return _check_bool
    if hint is bytes:
        return _check_bytes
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


def _check_bool(value: Any, path: str) -> bool:
    if not isinstance(value, bool):
        raise DecodeError(f"{path}: expected true or false, got {value!r}")
    return value


def _check_str(value: Any, path: str) -> str:
    if not isinstance(value, str):
        raise DecodeError(f"{path}: expected a string, got {type(value).__name__}")
    return value


def _check_bytes(value: Any, path: str) -> bytes:
    if not isinstance(value, bytes):
        raise DecodeError(f"{path}: expected bytes, got {type(value).__name__}")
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
    item = checker(args[0])

    def check(value: Any, path: str) -> tuple[Any, ...]:
        if not isinstance(value, list | tuple):
            raise DecodeError(f"{path}: expected an array, got {type(value).__name__}")
        if len(value) > MAX_ITEMS:
            raise DecodeError(f"{path}: {len(value)} items exceed the bound of {MAX_ITEMS}")
        return tuple(item(v, f"{path}[{i}]") for i, v in enumerate(value))
    return check


def _dataclass_checker(cls: type[Any]) -> Check:
    hints = typing.get_type_hints(cls)
    fields = [(f.name, checker(hints[f.name])) for f in dataclasses.fields(cls)]
    names = {name for name, _ in fields}
    # fields added later with a default (TrackList.blind, the survey's fields): an older
    # payload lacks them
    later = {f.name for f in dataclasses.fields(cls)
             if f.default is not dataclasses.MISSING
             and (f.name in _ADDED_FIELDS or f.metadata.get("added_later"))}

    def check(value: Any, path: str) -> Any:
        if not isinstance(value, dict):
            raise DecodeError(f"{path}: expected a map, got {type(value).__name__}")
        if not names.issuperset(value) or not names - later <= set(value):
            _explain_fields(value, names, path, names - later)
        obj = cls(**{name: fn(value[name], f"{path}.{name}") for name, fn in fields
                     if name in value})
        if cls is Track:
            _check_track(obj, path)
        return obj
    return check


def _check_track(track: Track, path: str) -> None:
    """The array lengths a :class:`Track` promises (both decode paths use this)."""
    if len(track.covariance) != COVARIANCE_LENGTH:
        raise DecodeError(f"{path}.covariance: expected {COVARIANCE_LENGTH} values "
                          f"(4x4 row-major), got {len(track.covariance)}")
    if len(track.measurement) not in (0, 2):
        raise DecodeError(f"{path}.measurement: expected () or (x, y), got "
                          f"{len(track.measurement)} values")


def _explain_fields(value: dict[Any, Any], names: set[str], path: str,
                    required: set[str]) -> None:
    extra = sorted(map(str, set(value) - names))
    if extra:
        raise DecodeError(f"{path}.{extra[0]}: unexpected field")
    missing = sorted(required - set(value))
    raise DecodeError(f"{path}.{missing[0]}: missing field")
