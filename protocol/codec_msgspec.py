"""The hot messages (truth and track lists) through msgspec: C encode, C decode into the
message classes themselves.

The wire stays the msgpack maps of :mod:`protocol.codec`, whose msgpack route stays the
reference. msgspec decodes a payload straight into the frozen dataclasses (types checked
in C, no per-field Python), where the reference unpacks to dicts and builds each object
in Python: a track list of 10 in about half the time, a truth message in under half
(benchmarks/codec_speed.py). msgspec is laxer than the codec in three ways, each closed
here: it ignores extra fields and fills missing ones (so the
object must re-encode to exactly the payload: then every field was there, in order,
with its canonical type), it takes NaN and infinities (so all floats of the message must
sum to a finite value, summed in C), and it knows no array bounds (so the tuples'
lengths are checked). Whatever fails a check returns None and the reference decides,
naming the field; the fast route accepts a subset of what the reference accepts and
builds equal objects (tests/unit/protocol/test_codec_msgspec.py, with hypothesis).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable, Hashable
from enum import StrEnum
from functools import cache
from itertools import chain
from operator import attrgetter
from typing import Any

import msgspec

from protocol.messages import SCHEMA_VERSION, Track, TrackList, WorldTruth

__all__ = ["HOT", "decode_hot", "encode_hot"]

HOT: frozenset[type[Any]] = frozenset({WorldTruth, TrackList})
"""The classes of every frame's payloads: the only ones that take this route."""
MAX_ITEMS = 10_000  # protocol.codec.MAX_ITEMS (that module imports this one)
COVARIANCE_LENGTH = 16
SCALARS = (int, str, bool, bytes)


def _hook(value: Any) -> Any:
    """Like the reference's ``default``: numpy scalars as their Python value."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"cannot serialize {type(value).__name__}")


_ENCODER = msgspec.msgpack.Encoder(enc_hook=_hook)


def encode_hot(msg: Any) -> bytes | None:
    """The msgpack bytes of a hot message (the reference's bytes), or None on any
    value msgspec cannot pack: the reference then packs it or names the fault."""
    try:
        return _ENCODER.encode(msg)
    except (TypeError, ValueError, OverflowError):
        return None


def decode_hot(data: bytes | bytearray | memoryview, cls: type[Any]) -> Any | None:
    """``data`` decoded as hot class ``cls`` when it is exactly what :func:`encode_hot`
    makes of a valid message, else None (the reference decodes or rejects)."""
    try:
        obj = _decoder(typing.cast(Hashable, cls)).decode(data)
    except (msgspec.DecodeError, TypeError, ValueError):
        return None
    if obj.schema_version != SCHEMA_VERSION or not _sound(typing.cast(Hashable, cls))(obj):
        return None
    if _ENCODER.encode(obj) != data:
        return None
    return obj


@cache
def _decoder(cls: Any) -> msgspec.msgpack.Decoder[Any]:
    return msgspec.msgpack.Decoder(cls)


@cache
def _sound(cls: Any) -> Callable[[Any], bool]:
    """A check (generated once per class) that the message's floats are finite and its
    arrays within bounds: what msgspec does not check and the reference does.

    All floats of the message are summed in C (``sum(map(sum, map(attrgetter(...),
    items)))``):
    a NaN or an infinity makes the sum non-finite; so can an overflow of finite values,
    which only hands the payload to the reference.
    """
    env: dict[str, Any] = {"isfinite": math.isfinite, "MAX": MAX_ITEMS, "COV": COVARIANCE_LENGTH,
                           "chain": chain}
    floats: list[str] = []
    bounds: list[str] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint, at = hints[f.name], f"o.{f.name}"
        if hint is float:
            floats.append(at)
        elif _is_scalar(hint):
            continue
        elif dataclasses.is_dataclass(hint):
            sub = typing.get_type_hints(hint)
            for g in dataclasses.fields(typing.cast(Any, hint)):
                if sub[g.name] is float:
                    floats.append(f"{at}.{g.name}")
                elif not _is_scalar(sub[g.name]):
                    raise TypeError(f"{cls.__name__}.{f.name}.{g.name}: not a flat field")
        elif typing.get_args(hint)[0] is float:
            floats.append(f"sum({at})")
            bounds.append(f"len({at}) <= MAX")
        else:
            item = typing.get_args(hint)[0]
            bounds.append(f"len({at}) <= MAX")
            floats += _item_floats(item, at, f.name, bounds, env)
    code = ["def sound(o):",
            f"    if not ({' and '.join(bounds) or 'True'}):", "        return False",
            f"    return isfinite({' + '.join(floats) or '0.0'})"]
    exec("\n".join(code), env)  # noqa: S102
    sound: Callable[[Any], bool] = env["sound"]
    return sound


def _item_floats(item: Any, at: str, name: str, bounds: list[str], env: dict[str, Any]
                 ) -> list[str]:
    """The float sum (and, into ``bounds``, the array bounds) of a tuple of messages.

    One pass in C: the items' float fields read as one tuple per item (one attrgetter
    of them all), chained with each item's float arrays, each summed, the sums summed.
    """
    if not dataclasses.is_dataclass(item):
        raise TypeError(f"{name}: no fast check for items of {item!r}")
    scalars, arrays = [], []
    hints = typing.get_type_hints(item)
    for g in dataclasses.fields(typing.cast(Any, item)):
        hint = hints[g.name]
        if hint is float:
            scalars.append(g.name)
        elif _is_scalar(hint):
            continue
        elif typing.get_origin(hint) is tuple and typing.get_args(hint)[0] is float:
            arrays.append(g.name)
            env[f"g_{name}_{g.name}"] = attrgetter(g.name)
        else:
            raise TypeError(f"{name}.{g.name}: no fast check for {hint!r}")
    parts = [f"map(g_{name}_{a}, {at})" for a in arrays]
    if scalars:  # two names or more: the getter gives a tuple, one name: wrap it
        env[f"g_{name}"] = attrgetter(*scalars, *([] if len(scalars) > 1 else [scalars[0]]))
        parts.insert(0, f"map(g_{name}, {at})")
    if item is Track:  # the array lengths of protocol.codec._check_track
        bounds += [f"set(map(len, map(g_{name}_covariance, {at}))) <= {{COV}}",
                   f"set(map(len, map(g_{name}_measurement, {at}))) <= {{0, 2}}"]
    else:
        bounds += [f"max(map(len, map(g_{name}_{a}, {at})), default=0) <= MAX"
                   for a in arrays]
    return [f"sum(map(sum, chain({', '.join(parts)})))"] if parts else []


def _is_scalar(hint: Any) -> bool:
    return hint in SCALARS or (isinstance(hint, type) and issubclass(hint, StrEnum))
