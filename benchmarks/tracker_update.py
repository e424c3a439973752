"""Time ``TrackerObserver.update`` per world frame at 10, 100 and 1000 obstacles in view.

The obstacles circle the UAV's ground point (so they stay in the footprint), at radii
0.5-7 m and speeds 0.2-1.5 m/s; the sensor and tracker use the scenario defaults
(circle footprint of 8 m, 0.05 m noise, p_d 0.95, clutter 0.5 per frame, CV model).
Prints the median and 99th percentile over the timed frames, after a warm-up that lets
the tracks confirm. Numbers are for the README, never asserted.

    python benchmarks/tracker_update.py --counts 10 100 1000 --frames 300
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from protocol.messages import ObstacleTruth, VehicleState
from protocol.scenario import Scenario, SensorConfig, TrackerConfig
from uav_observer import TrackerObserver


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[10, 100, 1000],
                        help="obstacle counts in the footprint (default: 10 100 1000)")
    parser.add_argument("--frames", type=int, default=300, help="timed frames (default: 300)")
    parser.add_argument("--warmup", type=int, default=20, help="untimed frames first (default: 20)")
    parser.add_argument("--model", choices=("cv", "ca"), default="cv", help="tracker model")
    parser.add_argument("--seed", type=int, default=0, help="scenario seed (default: 0)")
    parser.add_argument("--gc", action=argparse.BooleanOptionalAction, default=True,
                        help="keep Python's garbage collector on while timing (default: on; "
                             "its gen-2 passes dominate p99 at 1000 tracks)")
    return parser.parse_args(argv)


def orbiting_obstacles(
    count: int, seed: int, centre: tuple[float, float]
) -> Callable[[float], tuple[ObstacleTruth, ...]]:
    """A function tick -> obstacles circling ``centre`` (m) at constant speed."""
    rng = np.random.default_rng([seed, 99])
    radius = np.sqrt(rng.uniform(0.5**2, 7.0**2, count))
    speed = rng.uniform(0.2, 1.5, count)
    phase = rng.uniform(0.0, 2.0 * math.pi, count)
    sense = rng.choice((-1.0, 1.0), count)
    omega = sense * speed / radius

    def at(t: float) -> tuple[ObstacleTruth, ...]:
        angle = phase + omega * t
        x = centre[0] + radius * np.cos(angle)
        y = centre[1] + radius * np.sin(angle)
        vx = -radius * omega * np.sin(angle)
        vy = radius * omega * np.cos(angle)
        return tuple(ObstacleTruth(i, r[0], r[1], r[2], r[3], 0.25) for i, r in enumerate(
            np.column_stack((x, y, vx, vy)).tolist()))

    return at


def time_count(count: int, args: argparse.Namespace) -> tuple[float, float, float]:
    """Median and p99 update time (ms) and mean published tracks."""
    scenario = Scenario(seed=args.seed, sensor=SensorConfig(perception="tracker"),
                        tracker=TrackerConfig(model=args.model))
    scenario = dataclasses.replace(scenario, obstacles=dataclasses.replace(
        scenario.obstacles, count=count))
    observer = TrackerObserver(scenario)
    uav = VehicleState(*scenario.uav.hover_point, z=-scenario.uav.altitude)
    motion = orbiting_obstacles(count, args.seed, scenario.uav.hover_point)
    dt = scenario.map.dt
    times, published = [], []
    if not args.gc:
        gc.disable()
    for tick in range(args.warmup + args.frames):
        t = tick * dt
        obstacles = motion(t)
        start = time.perf_counter()
        tracks = observer.update(obstacles, uav, tick, t)
        elapsed = time.perf_counter() - start
        if tick >= args.warmup:
            times.append(elapsed * 1e3)
            published.append(len(tracks.tracks))
    gc.enable()
    return (float(np.median(times)), float(np.percentile(times, 99)),
            float(np.mean(published)))


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    print(f"TrackerObserver.update, model {args.model}, {args.frames} frames after "
          f"{args.warmup} warm-up, default noise, gc {'on' if args.gc else 'off'}")
    print(f"{'obstacles':>10} {'median ms':>10} {'p99 ms':>10} {'tracks':>8}")
    for count in args.counts:
        median, p99, tracks = time_count(count, args)
        print(f"{count:>10d} {median:>10.3f} {p99:>10.3f} {tracks:>8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
