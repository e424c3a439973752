"""Check that REF's tracker and this checkout's give the same tracks, to the last bit.

Feeds ``Tracker.update`` seeded sensor frames of obstacles circling the UAV (as
benchmarks/tracker_update.py draws them) for every combination of obstacle count, seed,
model (CV, CA), clutter and noise (light, heavy), and, on odd seeds, a footprint at a map
corner with ``tracker.mirror_at_border``, with a frame every 0.1 s and now and then a
late one. Each case hashes every array of every frame's track set (ids, states,
covariances, radii, hits, history, misses, age, confirmation, last detection) and the
next id. ``--baseline REF`` runs the cases under REF's code and this checkout's
(benchmarks/baseline.py) and prints the cases whose hashes differ; exit 1 if any does.

    python benchmarks/tracker_same.py --baseline bdd2bd0 --seeds 5
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Rows, side_by_side, without  # noqa: E402
from tracker_update import orbiting_obstacles  # noqa: E402

from protocol.messages import VehicleState  # noqa: E402
from protocol.scenario import Scenario, SensorConfig, TrackerConfig  # noqa: E402
from uav_observer.sensor import sense  # noqa: E402
from uav_observer.sensors import make_sensor  # noqa: E402
from uav_observer.tracker import Tracker  # noqa: E402

FIELDS = ("ids", "x", "P", "radius", "hits", "history", "misses", "age", "confirmed", "z")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[3, 10, 40, 100, 400],
                        help="obstacle counts (default: 3 10 40 100 400)")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per case (default: 3)")
    parser.add_argument("--frames", type=int, default=150,
                        help="frames per case, a quarter of it above 100 obstacles "
                             "(default: 150)")
    parser.add_argument("--baseline", metavar="REF", default=None,
                        help="run the cases under REF's code too and compare")
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def case_digest(count: int, seed: int, model: Literal["cv", "ca"], clutter: float,
                noise: float, frames: int) -> tuple[str, int]:
    """The hash of one case's track sets, and the number of tracks over its frames."""
    mirror = seed % 2 == 1
    scenario = Scenario(seed=seed, sensor=SensorConfig(perception="tracker", clutter_rate=clutter,
                                                       position_noise=noise),
                        tracker=TrackerConfig(model=model, mirror_at_border=mirror))
    scenario = dataclasses.replace(scenario, obstacles=dataclasses.replace(
        scenario.obstacles, count=count))
    tracker = Tracker.from_scenario(scenario)
    centre = (3.0, 3.0) if mirror else scenario.uav.hover_point
    uav = VehicleState(*centre, z=-scenario.uav.altitude)
    motion = orbiting_obstacles(count, seed, centre)
    rng, sensor = np.random.default_rng([seed, 1]), make_sensor(scenario.sensor)
    state, digest, tracks = tracker.initial_state(), hashlib.sha256(), 0
    for k in range(frames):
        t = k * scenario.map.dt + (0.05 if seed % 3 == 2 and k % 7 == 3 else 0.0)
        detections, _ = sense(motion(t), uav, scenario.sensor, rng, scenario.obstacles.radius,
                              sensor)
        state = tracker.update(state, detections, t)
        for name in FIELDS:
            digest.update(np.ascontiguousarray(getattr(state.tracks, name)).tobytes())
        digest.update(str(state.next_id).encode())
        tracks += len(state.tracks)
    return digest.hexdigest(), tracks


def run_cases(args: argparse.Namespace) -> Rows:
    rows: Rows = []
    for count in args.counts:
        frames = args.frames if count <= 100 else max(1, args.frames // 4)
        for seed in range(args.seeds):
            for model in ("cv", "ca"):
                for clutter, noise in ((0.5, 0.05), (5.0, 0.3)):
                    digest, tracks = case_digest(count, seed, model, clutter, noise, frames)
                    rows.append({"obstacles": count, "seed": seed, "model": model,
                                 "clutter": clutter, "noise": noise, "frames": frames,
                                 "digest": digest, "tracks": tracks})
    return rows


def _key(row: dict[str, Any]) -> tuple[Any, ...]:
    return row["obstacles"], row["seed"], row["model"], row["clutter"], row["noise"]


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    if args.baseline is None:
        rows = run_cases(args)
        if args.json:
            print(json.dumps(rows))
        else:
            for r in rows:
                print(" ".join(str(r[k]) for k in r))
        return 0
    [(old, new)] = side_by_side(Path(__file__), args.baseline, without(argv, ("--baseline",)),
                                1, _key)
    differ = [o for o, n in zip(old, new, strict=True) if o["digest"] != n["digest"]]
    tracks = sum(int(r["tracks"]) for r in new)
    print(f"{len(new)} cases, {tracks:,} track-frames: {len(differ)} differ from "
          f"{args.baseline}")
    for row in differ:
        print("  differs:", *(f"{k}={row[k]}" for k in ("obstacles", "seed", "model", "clutter",
                                                         "noise")))
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
