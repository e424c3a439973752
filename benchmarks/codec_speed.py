"""Codec speed: encode and decode of WorldTruth / TrackList with 10 and 100 items.

Decode is timed on the fast path (exact, valid data) and, for comparison, on the full
field-by-field checker that names the field of any rejection.

    python benchmarks/codec_speed.py [--counts 10 100] [--number 200]
"""

from __future__ import annotations

import argparse
import sys
import timeit
from collections.abc import Hashable
from typing import Any, cast

import msgpack

from protocol.codec import checker, decode, encode
from protocol.messages import ObstacleTruth, Track, TrackList, VehicleState, WorldTruth


def samples(n: int) -> list[Any]:
    cov = tuple(float(i) for i in range(16))
    obstacles = tuple(ObstacleTruth(i, 1.0, 2.0, 0.1, 0.2, 0.3) for i in range(n))
    tracks = tuple(Track(i, 1.0, 2.0, 0.1, 0.2, cov, 0.3, hits=3, age=4, measurement=(1.0, 2.0))
                   for i in range(n))
    return [WorldTruth(1, 0.1, 5, obstacles, VehicleState(1.0, 2.0), VehicleState(3.0, 4.0)),
            TrackList(1, 0.1, 5, tracks)]


def best_us(fn: Any, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--counts", type=int, nargs="+", default=[10, 100],
                   help="items per message (default: 10 100)")
    p.add_argument("--number", type=int, default=200,
                   help="calls per timing; the best of 5 is kept (default: %(default)s)")
    args = p.parse_args()
    print("| message | bytes | encode (us) | decode (us) | full checker decode (us) |")
    print("|---|---|---|---|---|")
    for n in args.counts:
        for msg in samples(n):
            cls, payload = type(msg), encode(msg)
            check = checker(cast(Hashable, cls))

            def full(payload: bytes = payload, check: Any = check, name: str = cls.__name__
                     ) -> Any:
                return check(msgpack.unpackb(payload, raw=False), name)
            print(f"| {cls.__name__}, {n} items | {len(payload)} | "
                  f"{best_us(lambda m=msg: encode(m), args.number):.1f} | "
                  f"{best_us(lambda p=payload, c=cls: decode(p, c), args.number):.1f} | "
                  f"{best_us(full, args.number):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
