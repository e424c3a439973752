"""Codec and MAVLink speed: every frame's payloads, encoded and decoded, per message.

The codec rows: encode and decode of WorldTruth / TrackList with 10 and 100 items, and
(for comparison) the full field-by-field checker that names the field of any rejection.
The MAVLink rows: the three hot messages of a frame, the drone's pose in
(LOCAL_POSITION_NED + ATTITUDE parsed into a VehicleState), the setpoint out (packed)
and in (parsed into a VelocityCommand). ``--baseline REF`` times REF's code and this
checkout's side by side (benchmarks/baseline.py: alternating child processes, the lower
of each side's rounds) and ``--csv`` writes figure, unit, old, new and the speed-up (old / new).

    python benchmarks/codec_speed.py [--counts 10 100] [--number 200]
    python benchmarks/codec_speed.py --baseline bdd2bd0 --rounds 3 --csv wire.csv
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import timeit
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any, cast

import msgpack

sys.path.insert(0, str(Path(__file__).resolve().parent))

from protocol.codec import checker, decode, encode  # noqa: E402
from protocol.messages import (  # noqa: E402
    ObstacleTruth,
    Track,
    TrackList,
    VehicleState,
    VelocityCommand,
    WorldTruth,
)


def samples(n: int) -> list[Any]:
    cov = tuple(float(i) for i in range(16))
    obstacles = tuple(ObstacleTruth(i, 1.0, 2.0, 0.1, 0.2, 0.3) for i in range(n))
    tracks = tuple(Track(i, 1.0, 2.0, 0.1, 0.2, cov, 0.3, hits=3, age=4, measurement=(1.0, 2.0))
                   for i in range(n))
    return [WorldTruth(1, 0.1, 5, obstacles, VehicleState(1.0, 2.0), VehicleState(3.0, 4.0)),
            TrackList(1, 0.1, 5, tracks)]


def best_us(fn: Any, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def mavlink_cases() -> list[tuple[str, Callable[[], object]]]:
    """The frame's three MAVLink steps, as the processes run them."""
    from protocol.mavlink import (
        MavlinkParser,
        MavlinkWriter,
        state_from,
        velocity_command_from,
    )
    state, cmd = VehicleState(1.0, 2.0, -5.0, 0.1, 0.2, 0.0, 0.3), VelocityCommand(
        3, 0.3, 1.0, -0.5)
    writer, parser, uav = MavlinkWriter(245, 191), MavlinkParser(), MavlinkWriter(2, 1)
    pose = uav.local_position(state, 0.3) + uav.attitude(state, 0.3)
    setpoint = writer.velocity_setpoint(cmd)

    def parse_pose() -> object:
        by_type = {m.get_type(): m for m in parser.parse(pose)}
        return state_from(by_type["LOCAL_POSITION_NED"], by_type.get("ATTITUDE"))

    return [("MAVLink: parse the drone pose (2 frames)", parse_pose),
            ("MAVLink: pack the setpoint", lambda: writer.velocity_setpoint(cmd)),
            ("MAVLink: parse the setpoint",
             lambda: velocity_command_from(parser.parse(setpoint)[0], 0.1))]


def measure(counts: list[int], number: int) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for n in counts:
        for msg in samples(n):
            cls, payload = type(msg), encode(msg)
            check = checker(cast(Hashable, cls))

            def full(payload: bytes = payload, check: Any = check, name: str = cls.__name__
                     ) -> Any:
                return check(msgpack.unpackb(payload, raw=False), name)
            what = f"{cls.__name__}, {n} items ({len(payload)} B)"
            rows += [
                {"figure": f"codec: encode {what}",
                 "us": best_us(lambda m=msg: encode(m), number)},
                {"figure": f"codec: decode {what}",
                 "us": best_us(lambda p=payload, c=cls: decode(p, c), number)},
                {"figure": f"codec: full checker decode {what}", "us": best_us(full, number)}]
    rows += [{"figure": label, "us": best_us(fn, number * 5)} for label, fn in mavlink_cases()]
    return rows


def compare(args: argparse.Namespace, argv: list[str]) -> list[dict[str, Any]]:
    from baseline import side_by_side, without

    pairs = side_by_side(Path(__file__), args.baseline, without(
        argv, ("--baseline", "--rounds", "--csv")), args.rounds, lambda r: (r["figure"],))
    rows = []
    for j, first in enumerate(pairs[0][0]):
        old = min(p[0][j]["us"] for p in pairs)
        new = min(p[1][j]["us"] for p in pairs)
        rows.append({"figure": first["figure"], "unit": "us", "old": round(old, 2),
                     "new": round(new, 2), "speedup": round(old / new, 2),
                     "baseline": args.baseline, "load": f"{os.getloadavg()[0]:.2f}"})
    return rows


def main() -> int:
    argv = sys.argv[1:]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--counts", type=int, nargs="+", default=[10, 100],
                   help="items per message (default: 10 100)")
    p.add_argument("--number", type=int, default=200,
                   help="calls per timing; the best of 5 is kept (default: %(default)s)")
    p.add_argument("--baseline", metavar="REF", default=None,
                   help="also time REF's code, side by side, and print the ratio")
    p.add_argument("--rounds", type=int, default=1,
                   help="with --baseline: alternating runs per side (default: 1)")
    p.add_argument("--csv", type=Path, default=None, help="with --baseline: write the rows")
    p.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.json:
        print(json.dumps(measure(args.counts, args.number)))
        return 0
    if args.baseline is None:
        print("| figure | us |\n|---|---|")
        for row in measure(args.counts, args.number):
            print(f"| {row['figure']} | {row['us']:.1f} |")
        return 0
    rows = compare(args, argv)
    print(f"| figure | {args.baseline} (us) | this checkout (us) | speed-up |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r['figure']} | {r['old']:.1f} | {r['new']:.1f} | {r['speedup']:.2f} |")
    if args.csv is not None:
        from baseline import write_csv

        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
