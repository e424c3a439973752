"""Time each planner's ``plan`` per frame on recorded episodes.

Records ``--episodes`` seeded episodes of ``--scenario`` (default: the paper's) at
``--obstacles`` with the sampling planner, so the frames are the situations a planner
meets on the way. Then replays every frame's tracks and robot state through a fresh
instance of each planner and times each call. Prints the median and 99th percentile per
planner. ``--perception tracker`` times them on the UAV's tracks (noisy, with covariance)
instead of the scenario's own perception. For the README, never asserted.

    python benchmarks/planner_time.py --obstacles 10 --episodes 20
    python benchmarks/planner_time.py --scenario compose/scenarios/paper-rover.toml \
        --perception tracker --planners sampling
"""

from __future__ import annotations

import argparse
import gc
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from compose.run.inprocess import run_episode
from protocol.scenario import load_scenario, with_overrides
from ugv_planner.registry import make_planner

PAPER = Path(__file__).resolve().parents[1] / "compose" / "scenarios" / "paper.toml"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default=str(PAPER), help="default: paper.toml")
    parser.add_argument("--obstacles", type=int, default=10,
                        help="obstacles per episode (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=20,
                        help="seeded episodes per planner (default: %(default)s)")
    parser.add_argument("--planners", nargs="+",
                        default=["paper", "straight", "vo", "orca", "sampling"],
                        help="planner names to time (default: the five built-in ones)")
    parser.add_argument("--perception", choices=("ideal", "tracker"), default=None,
                        help="the tracks the planners see (default: the scenario's)")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    fields: dict[str, object] = {"obstacles.count": args.obstacles, "planner.name": "sampling"}
    if args.perception is not None:
        fields["sensor.perception"] = args.perception
    base = with_overrides(load_scenario(args.scenario), fields)
    episodes = [run_episode(with_overrides(base, {"seed": s}), record=True).recording
                for s in range(args.episodes)]
    for name in args.planners:
        times: list[float] = []
        for s, rec in enumerate(episodes):
            assert rec is not None
            planner = make_planner(with_overrides(base, {"seed": s, "planner.name": name}))
            gc.disable()
            for truth, tracks in zip(rec.truths, rec.tracks, strict=False):
                t0 = time.perf_counter()
                planner.plan(tracks, truth.ugv, truth.tick, truth.t)
                times.append(time.perf_counter() - t0)
            gc.enable()
        us = np.array(times) * 1e6
        print(f"{name:>9}: median {np.median(us):7.1f} us, p99 {np.percentile(us, 99):7.1f} us "
              f"({us.size} frames, {args.obstacles} obstacles)")


if __name__ == "__main__":
    main()
