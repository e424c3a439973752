"""Multi-process loop rate: lockstep frames/s and truth -> tracks -> setpoint round trip.

For 10 and 100 obstacles it runs a mission as real processes (``compose.launcher.up``)
and reads world_sim's own measurement (frame k published -> setpoint for k received,
one clock, so no clock sync is involved). Beside it, the floor: a raw Zenoh ping-pong
between two Python processes with a payload of the truth message's size. With
``--realtime`` it also runs realtime mode, where the figure is the latency the stack
adds from truth to setpoint.

    python benchmarks/lockstep_rate.py
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

from compose.launcher import free_port, up
from protocol.codec import encode
from protocol.scenario import Scenario, load_scenario, with_overrides
from world_sim import World

ROOT = Path(__file__).resolve().parent.parent
PONGER = """
import json, sys, threading, zenoh
c = zenoh.Config(); c.insert_json5("mode", '"peer"')
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
with zenoh.open(c) as s:
    pub = s.declare_publisher("bench/pong", express=True)
    s.declare_subscriber("bench/ping", lambda smp: pub.put(smp.payload.to_bytes()))
    print("ready", flush=True)
    sys.stdin.read()
"""
LINE = re.compile(r"frames_per_s=([\d.]+) truth_to_setpoint_ms median=([\d.]+) p99=([\d.]+)")


def bench_scenario(obstacles: int, mode: str, speed_factor: float) -> Scenario:
    """A long collision-free-ish mission: a 40 x 40 m map, small bodies."""
    return with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"), {
        "map.width": 40.0, "map.height": 40.0, "waypoints": [[40.0, 40.0]],
        "obstacles.count": obstacles, "obstacles.radius": 0.05, "ugv.radius": 0.05,
        "planner.safe_zone_distance": 0.05, "planner.name": "straight",
        "timing.mode": mode, "timing.speed_factor": speed_factor})


def ping_pong(payload: bytes, n: int) -> tuple[float, float]:
    """Median and p99 round trip (ms) of a raw Zenoh peer-to-peer ping-pong."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    pong = subprocess.Popen([sys.executable, "-c", PONGER, endpoint], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        if pong.stdout is None or pong.stdout.readline().strip() != "ready":
            raise SystemExit("the ponger process did not start")
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints", "[]")
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        with zenoh.open(conf) as s:
            sub = s.declare_subscriber("bench/pong")
            pub = s.declare_publisher("bench/ping", express=True)
            deadline = time.monotonic() + 10
            while sub.try_recv() is None and time.monotonic() < deadline:
                pub.put(payload)  # until the route exists
                time.sleep(0.05)
            while sub.try_recv() is not None:
                pass
            rtts = []
            for _ in range(n):
                t0 = time.perf_counter()
                pub.put(payload)
                sub.recv()
                rtts.append(time.perf_counter() - t0)
            sub.undeclare()  # type: ignore[no-untyped-call]
    finally:
        pong.communicate("")
    q = statistics.quantiles(rtts, n=100, method="inclusive")
    return statistics.median(rtts) * 1e3, q[98] * 1e3


def mission(scenario: Scenario, label: str) -> tuple[float, float, float, int]:
    with tempfile.TemporaryDirectory() as logs:
        result = up(scenario, f"bench-{label}", log_dir=logs, status=None)
        text = (Path(logs) / "world_sim.log").read_text()
    match = LINE.search(text)
    if match is None:
        raise SystemExit(f"no latency line in world_sim's log ({result.outcome}):\n{text}")
    fps, median, p99 = (float(g) for g in match.groups())
    return fps, median, p99, len(result.collector.truths)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--counts", type=int, nargs="+", default=[10, 100])
    p.add_argument("--pings", type=int, default=2000)
    p.add_argument("--realtime", action=argparse.BooleanOptionalAction, default=True)
    args = p.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, zenoh peers on loopback")
    print("| setup | frames | frames/s | round trip median (ms) | p99 (ms) |")
    print("|---|---|---|---|---|")
    for n in args.counts:
        truth = encode(World(bench_scenario(n, "lockstep", 1.0)).truth)
        median, p99 = ping_pong(truth, args.pings)
        print(f"| raw Zenoh ping-pong, {len(truth)} B (a {n}-obstacle truth) | {args.pings} "
              f"| - | {median:.3f} | {p99:.3f} |", flush=True)
        fps, median, p99, frames = mission(bench_scenario(n, "lockstep", 1.0), f"ls{n}")
        print(f"| lockstep, {n} obstacles | {frames} | {fps:.0f} | {median:.3f} | {p99:.3f} |",
              flush=True)
        if args.realtime:
            fps, median, p99, frames = mission(bench_scenario(n, "realtime", 1.0), f"rt{n}")
            print(f"| realtime x1, {n} obstacles (truth -> setpoint latency) | {frames} "
                  f"| {fps:.1f} | {median:.3f} | {p99:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
