"""Where a lockstep frame's round trip goes: per process, per step, on one clock.

Runs lockstep missions as ``cosim up`` does (``benchmarks/lockstep_rate.py``'s scenario)
with ``COSIM_TRACE`` set, so world_sim, uav_observer and ugv_planner mark each frame's
steps (``protocol.shell.trace``: ``perf_counter_ns``, CLOCK_MONOTONIC, one clock for the
host's processes), and prints the median of each interval of the round trip
(world_sim's truth ``put`` returned -> the setpoint for that frame taken by its loop):

- the three hops' transit, from the sender's ``put`` returning to the receiver's
  subscriber callback starting (the relay floor's hops measure the same plus the relay's
  own ``put``);
- in each receiver, callback -> step (a hand-over or a lock), decode, work, encode,
  ``put``.

The marks cost about 0.1 us each (a dozen per frame and process); with ``COSIM_TRACE``
unset they are not made. ``--in-process`` first times the same steps warm in this one
process (what a frame's Python work costs without the processes around it).

    python benchmarks/frame_trace.py [--obstacles 10] [--cpu auto|none] [--repeat 1]
                                     [--in-process]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import re
import statistics
import sys
import tempfile
import time
import timeit
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from lockstep_rate import LINE, bench_scenario, code_of, sides, sockets_of  # noqa: E402

from compose.run.launcher import LOWLATENCY_MAX_OBSTACLES, stack_cpu, up  # noqa: E402
from compose.run.local_sockets import SocketKind  # noqa: E402

Marks = dict[int, dict[str, int]]
"""tick -> stage -> ns (the stage's last mark in that frame)."""

# (label, process, stage from, process, stage to); "in*" is the last input's callback
ROWS = [
    ("hop 1: truth put returned -> observer's last input callback", "w", "published",
     "o", "in*"),
    ("observer: callback -> step (lock / hand-over)", "o", "in*", "o", "step"),
    ("observer: step -> decode (inbox take)", "o", "step", "o", "decode"),
    ("observer: decode the truth", "o", "decode", "o", "decoded"),
    ("observer: -> pose (bookkeeping)", "o", "decoded", "o", "pose"),
    ("observer: parse the UAV pose (MAVLink)", "o", "pose", "o", "posed"),
    ("observer: update (ideal observer)", "o", "posed", "o", "updated"),
    ("observer: stamp + encode the track list", "o", "updated", "o", "encoded"),
    ("hop 2: tracks put called -> planner's tracks callback", "o", "encoded",
     "p", "in tracks"),
    ("planner: callback -> step (lock / hand-over)", "p", "in tracks", "p", "decode"),
    ("planner: take + decode the track list", "p", "decode", "p", "decoded"),
    ("planner: frame logic + plan", "p", "decoded", "p", "planned"),
    ("planner: -> send", "p", "planned", "p", "send"),
    ("hop 3: setpoint packed and put -> world_sim's command callback", "p", "send",
     "w", "in command"),
    ("world_sim: callback -> loop has the setpoint (wake, parse)", "w", "in command",
     "w", "got"),
    ("round trip (world_sim's truth_to_setpoint)", "w", "published", "w", "got"),
    ("observer: put call returned (after what it woke ran, on one CPU)", "o",
     "encoded", "o", "put"),
    ("planner: pack + put call returned", "p", "send", "p", "put"),
    ("off the round trip: planner after its put (plan put, bookkeeping)", "p", "put",
     "p", "after"),
    ("off the round trip: world_sim step", "w", "got", "w", "stepped"),
    ("off the round trip: world_sim's three puts (+ MAVLink packing)", "w", "publish",
     "w", "published"),
]


def marks_of(path: Path) -> Marks:
    frames: Marks = defaultdict(dict)
    for tick, stage, ns in json.loads(path.read_text()):
        got = frames[tick]
        got[stage] = max(ns, got.get(stage, ns))
    for got in frames.values():
        inputs = [ns for stage, ns in got.items() if stage.startswith("in ")]
        if inputs:
            got["in*"] = max(inputs)
    return frames


def traced_mission(obstacles: int, frames: int, cpu: str, label: str,
                   sockets: SocketKind = "auto"
                   ) -> tuple[dict[str, Marks], str]:
    scenario = bench_scenario(obstacles, "lockstep", frames)
    with tempfile.TemporaryDirectory() as folder:
        os.environ["COSIM_TRACE"] = str(Path(folder) / "trace")
        try:
            result = up(scenario, f"trace-{label}", log_dir=folder, status=None,
               lowlatency=obstacles <= LOWLATENCY_MAX_OBSTACLES,
               cpu=stack_cpu(scenario) if cpu == "auto" else None, sockets=sockets)
        finally:
            del os.environ["COSIM_TRACE"]
        traces = {short: marks_of(Path(folder) / "trace" / f"{name}.json")
                  for short, name in (("w", "world_sim"), ("o", "uav_observer"),
                                      ("p", "ugv_planner"))}
        match = LINE.search((Path(folder) / "world_sim.log").read_text())
        line = (match.group(0) if match else "no latency line") + f" ({result.outcome})"
    return traces, line


def in_process_work(obstacles: int) -> list[tuple[str, float]]:
    """The critical path's Python steps, each timed warm in this process (us, the best
    of 7 runs of 500), on frame 0 of the benchmark's scenario."""
    from pymavlink.dialects.v20 import common as mavlink2

    from protocol.codec import decode, encode
    from protocol.mavlink import (
        PLANNER_SYSTEM,
        UAV_SYSTEM,
        MavlinkParser,
        MavlinkWriter,
        state_from,
        velocity_command_from,
    )
    from protocol.messages import TrackList, WorldTruth
    from uav_observer import make_observer
    from ugv_planner.registry import make_planner
    from world_sim import World

    scenario = bench_scenario(obstacles, "lockstep")
    truth = World(scenario).truth
    observer, planner = make_observer(scenario), make_planner(scenario)
    tracks = observer.update(truth.obstacles, truth.uav, truth.tick, truth.t)
    truth_bytes, tracks_bytes = encode(truth), encode(tracks)
    uav = MavlinkWriter(UAV_SYSTEM, 1)
    pose_bytes = uav.local_position(truth.uav, truth.t) + uav.attitude(truth.uav, truth.t)
    command, _ = planner.plan(tracks, truth.ugv, truth.tick, truth.t)
    tx = MavlinkWriter(PLANNER_SYSTEM, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER)
    setpoint = tx.velocity_setpoint(command)
    parser = MavlinkParser()

    def pose() -> object:
        by_type = {m.get_type(): m for m in parser.parse(pose_bytes)}
        return state_from(by_type["LOCAL_POSITION_NED"], by_type.get("ATTITUDE"))

    steps = [
        ("observer: decode the truth", lambda: decode(truth_bytes, WorldTruth)),
        ("observer: parse the UAV pose (MAVLink)", pose),
        ("observer: update (ideal observer)",
         lambda: observer.update(truth.obstacles, truth.uav, truth.tick, truth.t)),
        ("observer: stamp + encode the track list",
         lambda: encode(dataclasses.replace(tracks, stamp_ns=time.time_ns()))),
        ("planner: decode the track list", lambda: decode(tracks_bytes, TrackList)),
        (f"planner: plan ({scenario.planner.name})",
         lambda: planner.plan(tracks, truth.ugv, truth.tick, truth.t)),
        ("planner: pack the setpoint", lambda: tx.velocity_setpoint(command)),
        ("world_sim: parse the setpoint", lambda: velocity_command_from(
            parser.parse(setpoint)[0], scenario.map.dt)),
    ]
    return [(label, min(timeit.repeat(work, number=500, repeat=7)) / 500 * 1e6)
            for label, work in steps]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--obstacles", type=int, default=10,
                   help="obstacles of the traced missions (default: %(default)s)")
    p.add_argument("--cpu", choices=["auto", "none"], default="auto",
                   help="auto: the stack on one CPU, as cosim up runs lockstep; none: "
                        "left to the scheduler")
    p.add_argument("--frames", type=int, default=2000,
                   help="frames of each mission (default: %(default)s)")
    p.add_argument("--repeat", type=int, default=1, help="missions (default: 1)")
    p.add_argument("--sockets", choices=["auto", "unix", "tcp"], default="auto",
                   help="the missions' sockets: auto is what cosim up picks (Unix domain "
                        "sockets), tcp loopback TCP; REF's missions from before Unix "
                        "sockets run on TCP (default: %(default)s)")
    p.add_argument("--in-process", action="store_true",
                   help="first time the critical path's steps warm in this process")
    p.add_argument("--baseline", metavar="REF", default=None,
                   help="trace REF's code too (its processes), alternating with this one")
    p.add_argument("--csv", type=Path, default=None,
                   help="append each traced mission's intervals to this CSV")
    args = p.parse_args()
    if args.in_process:
        work = in_process_work(args.obstacles)
        print(f"in-process, warm, {args.obstacles} obstacles, load "
              f"{os.getloadavg()[0]:.2f}\n| step | us (best of 7 x 500) |\n|---|---|")
        for label, us in work:
            print(f"| {label} | {us:.1f} |")
        print(f"| sum | {sum(us for _, us in work):.1f} |\n", flush=True)
    with sides(args.baseline) as trees:
        for i in range(args.repeat):
            for side, tree in trees:
                with code_of(tree):
                    by, line = traced_mission(args.obstacles, args.frames, args.cpu,
                                              f"{args.cpu}{i}", sockets_of(tree, args.sockets))
                print(f"{side}", end="")
                rows = table(by, line, args)
                if args.csv is not None:
                    write_csv(args.csv, side.strip() or "this checkout", i, line, rows)
    return 0


def write_csv(path: Path, side: str, mission: int, line: str,
              rows: list[tuple[str, float, float, float]]) -> None:
    """Append one traced mission's intervals (us) to ``path``."""
    fresh = not path.exists()
    rate = re.search(r"frames_per_s=([\d.]+)", line)
    with path.open("a", newline="") as f:
        out = csv.writer(f)
        if fresh:
            out.writerow(["side", "mission", "interval", "median_us", "mean_us", "p90_us",
                          "frames_per_s", "load"])
        for label, median, mean, p90 in rows:
            out.writerow([side, mission, label, round(median, 1), round(mean, 1),
                          round(p90, 1), rate.group(1) if rate else "",
                          f"{os.getloadavg()[0]:.2f}"])


def table(by: dict[str, Marks], line: str, args: argparse.Namespace
          ) -> list[tuple[str, float, float, float]]:
    """Print the breakdown of one traced mission; its rows (label, median, mean, p90 us)."""
    ticks = sorted(set(by["w"]) & set(by["o"]) & set(by["p"]))[20:]  # warm-up
    print(f"{args.obstacles} obstacles, cpu {args.cpu}, {len(ticks)} frames, load "
          f"{os.getloadavg()[0]:.2f}; {line}")
    direct = sum(1 for k in ticks if by["p"][k].get("decoded", 0) > by["p"][k].get(
        "in tracks", 0))
    print(f"planner answered on the tracks' callback thread in {direct} of {len(ticks)}")
    print("| interval | median (us) | mean (us) | p90 (us) |")
    print("|---|---|---|---|")
    rows = []
    for label, pa, sa, pb, sb in ROWS:
        d = [(by[pb][k][sb] - by[pa][k][sa]) / 1e3 for k in ticks
             if sa in by[pa][k] and sb in by[pb][k]]
        if len(d) < 10:
            print(f"| {label} | - | - | - |")
            continue
        q = statistics.quantiles(d, n=10)
        print(f"| {label} | {statistics.median(d):.1f} | {statistics.fmean(d):.1f} | "
              f"{q[8]:.1f} |")
        rows.append((label, statistics.median(d), statistics.fmean(d), q[8]))
    print(flush=True)
    return rows


if __name__ == "__main__":
    sys.exit(main())
