"""Multi-process loop rate: lockstep frames/s and truth -> setpoint round trip, against the floor.

The floor is measured in the same run: a raw Zenoh relay of three hops between three
Python processes (A -> B -> C -> A, the lockstep frame's world_sim -> uav_observer ->
ugv_planner -> world_sim), B and C republishing from their subscriber callbacks, A timing
each round trip with a blocking ``recv()`` on its main thread. The payloads are those of
the frame: a truth message of the same size out, a track list's size on the middle hop,
a 65-byte MAVLink setpoint back. The relay's sessions have the processes' Zenoh config
(``protocol.shell.session.zenoh_config``), the same transport as the missions of that count:
``--transport auto`` is what ``cosim up`` picks (lowlatency up to 100 obstacles); and
the same placement: with ``--cpu auto`` (what ``cosim up`` does in lockstep) the three
processes of the stack run on one CPU, and so do the relay's three; and the same sockets:
``--sockets auto`` is what ``cosim up`` picks (Unix domain sockets for a peer run,
compose/run/local_sockets.py), ``tcp`` loopback TCP.

Then, for each obstacle count, a lockstep mission as real processes
(``compose.run.launcher.up``) and world_sim's own measurement (frame k published -> setpoint
for k received, one clock); with ``--realtime``, a realtime x1 mission of at least
``--realtime-frames`` frames, where the figure is the latency the stack adds from truth to
setpoint. Every line carries the 1-minute load average.

    python benchmarks/lockstep_rate.py [--counts 10 100] [--realtime-frames 3000]
                                       [--baseline REF --rounds 3]

With ``--baseline REF`` the lockstep missions run the stack's processes on REF's code
(``benchmarks/baseline.py`` exports it; the processes inherit ``PYTHONPATH``) and on this
checkout's, alternating ``--rounds`` times, in one run.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from compose.run.launcher import LOWLATENCY_MAX_OBSTACLES, free_port, stack_cpu, up
from compose.run.local_sockets import SocketDir, SocketKind, unix_sockets
from protocol.codec import encode
from protocol.scenario import Scenario, load_scenario, with_overrides
from uav_observer import make_observer
from world_sim import World

ROOT = Path(__file__).resolve().parent.parent
RELAY = """
import sys, zenoh
from protocol.shell.session import TransportOptions, zenoh_config
listen = tuple(sys.argv[6:7]) or ("tcp/127.0.0.1:0",)
c = zenoh_config(TransportOptions(connect=(sys.argv[1],), listen=listen,
                                  lowlatency=sys.argv[5] == "1"))
into, out, size = sys.argv[2], sys.argv[3], int(sys.argv[4])
reply = bytes(size)
with zenoh.open(c) as s:
    pub = s.declare_publisher(out, express=True,
                              congestion_control=zenoh.CongestionControl.BLOCK)
    s.declare_subscriber(into, lambda smp: pub.put(reply))
    print("ready", flush=True)
    sys.stdin.read()
"""
ORIGIN = """
import json, sys, time, zenoh
from protocol.shell.session import TransportOptions, zenoh_config
endpoint, n, size, fast = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "1"
truth = bytes(size)
with zenoh.open(zenoh_config(TransportOptions(listen=(endpoint,), lowlatency=fast))) as s:
    sub = s.declare_subscriber("bench/hop3")
    pub = s.declare_publisher("bench/hop1", express=True,
                              congestion_control=zenoh.CongestionControl.BLOCK)
    print("ready", flush=True)
    sys.stdin.readline()  # the relays are up
    deadline = time.monotonic() + 20
    while sub.try_recv() is None:  # until every route exists
        if time.monotonic() > deadline:
            print("the three-hop relay never closed", flush=True)
            sys.exit(1)
        pub.put(truth)
        time.sleep(0.05)
    time.sleep(0.2)
    while sub.try_recv() is not None:
        pass
    rtts = []
    for i in range(n + 200):
        t0 = time.perf_counter()
        pub.put(truth)
        sub.recv()
        if i >= 200:  # warm-up
            rtts.append(time.perf_counter() - t0)
    print(json.dumps(rtts), flush=True)
    sys.stdin.read()
"""
LINE = re.compile(r"frames=(\d+) frames_per_s=([\d.]+) truth_to_setpoint_ms "
                  r"median=([\d.]+) p99=([\d.]+) n=(\d+)(?: worst\(ms@tick\)=(\S+))?")
SETPOINT_BYTES = 65


@dataclass(frozen=True)
class Figure:
    frames: int
    per_s: float
    median_ms: float
    p99_ms: float
    worst: str = ""
    outcome: str = ""


@contextmanager
def code_of(tree: Path) -> Iterator[None]:
    """Processes started meanwhile import ``tree``'s packages first (PYTHONPATH)."""
    before = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = str(tree)
    try:
        yield
    finally:
        if before is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = before


@contextmanager
def sides(baseline: str | None) -> Iterator[list[tuple[str, Path]]]:
    """(label, code tree) of each side: this checkout, and REF's export first."""
    if baseline is None:
        yield [("", ROOT)]
        return
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from baseline import export_tree

    with tempfile.TemporaryDirectory(prefix="cosim-baseline-") as tmp:
        yield [(f"{baseline} ", export_tree(baseline, Path(tmp))), ("this checkout ", ROOT)]


def write_rows(path: Path, baseline: str, trees: list[tuple[str, Path]],
               best: dict[tuple[int, str], Figure], floors: dict[int, Figure],
               rates: dict[tuple[int, str], list[float]]) -> None:
    """Append each count's best lockstep mission per side, the median of its missions'
    frames/s, and its floor, to ``path``."""
    (old, _), (new, _) = trees
    fresh = not path.exists()
    with path.open("a", newline="") as f:
        out = csv.writer(f)
        if fresh:
            out.writerow(["figure", "unit", "old", "new", "speedup", "baseline", "load"])
        for n, floor in floors.items():
            a, b = best[n, old], best[n, new]
            out.writerow([f"lockstep: frames/s, {n} obstacles, one CPU (best mission)",
                          "frames/s", round(a.per_s), round(b.per_s),
                          round(b.per_s / a.per_s, 2), baseline, load()])
            m, k = statistics.median(rates[n, old]), statistics.median(rates[n, new])
            out.writerow([f"lockstep: frames/s, {n} obstacles, one CPU (median of "
                          f"{len(rates[n, new])} missions)", "frames/s", round(m), round(k),
                          round(k / m, 2), baseline, load()])
            out.writerow([f"lockstep: truth -> setpoint median, {n} obstacles", "ms",
                          a.median_ms, b.median_ms, round(a.median_ms / b.median_ms, 2),
                          baseline, load()])
            out.writerow([f"floor: raw Zenoh 3-hop relay round trips/s ({n} obstacles' "
                          "payloads, one CPU)", "frames/s", "", round(floor.per_s), "",
                          baseline, load()])


def sockets_of(tree: Path, asked: str) -> SocketKind:
    """The sockets a mission on ``tree``'s code gets: those asked, or loopback TCP for a
    tree from before Unix sockets (what its own launcher did)."""
    kind = cast(SocketKind, asked)
    return kind if (tree / "compose" / "run" / "local_sockets.py").is_file() else "tcp"


def load() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def bench_scenario(obstacles: int, mode: str, frames: int | None = None) -> Scenario:
    """A long mission: a 40 x 40 m map, bodies of 1 cm (a collision would end it
    early), the straight-line planner.

    With ``frames`` the UGV drives slowly enough for the mission to last that many
    frames (realtime: the p99 needs thousands)."""
    changes: dict[str, object] = {
        "map.width": 40.0, "map.height": 40.0, "waypoints": [[40.0, 40.0]],
        "obstacles.count": obstacles, "obstacles.radius": 0.01, "ugv.radius": 0.01,
        "planner.name": "straight",
        "timing.mode": mode, "timing.speed_factor": 1.0}
    if frames is not None:
        base = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
        seconds = 1.1 * frames * base.map.dt
        changes.update({"planner.speed": 40.0 * 2 ** 0.5 / seconds,
                        "map.timeout_per_metre": 2.0 * seconds / (40.0 * 2 ** 0.5)})
    return with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                          changes)


def frame_payloads(obstacles: int) -> tuple[bytes, int]:
    """Frame 0's truth message and the size of its track list (ideal perception)."""
    scenario = bench_scenario(obstacles, "lockstep")
    truth = World(scenario).truth
    tracks = make_observer(scenario).update(truth.obstacles, truth.uav, truth.tick, truth.t)
    return encode(truth), len(encode(tracks))


def relay_floor(truth: bytes, tracks_size: int, n: int, lowlatency: bool,
                cpu: int | None, unix: bool = False) -> Figure:
    """Round trip of a three-hop relay A -> B -> C -> A between three Python processes
    (none of them this one, whose Zenoh threads must not be pinned for the missions),
    all three on ``cpu`` when it is given; over Unix domain sockets with ``unix``."""
    folder = SocketDir("floor") if unix else None  # the sockets cosim up would use

    def at(name: str) -> list[str]:
        return [] if folder is None else [folder.endpoint(name)]

    try:
        endpoint = (at("origin") or [f"tcp/127.0.0.1:{free_port()}"])[0]
        return _relay(endpoint, at, truth, tracks_size, n, lowlatency, cpu)
    finally:
        if folder is not None:
            folder.remove()


def _relay(endpoint: str, at: Callable[[str], list[str]], truth: bytes, tracks_size: int,
           n: int, lowlatency: bool, cpu: int | None) -> Figure:
    fast = "1" if lowlatency else "0"

    def start(*argv: str) -> subprocess.Popen[str]:
        child = subprocess.Popen([sys.executable, "-c", *argv], stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, text=True)
        if cpu is not None:  # before it opens Zenoh: its threads inherit the CPU
            os.sched_setaffinity(child.pid, {cpu})
        if child.stdout is None or child.stdout.readline().strip() != "ready":
            raise SystemExit("a relay process did not start")
        return child

    origin = start(ORIGIN, endpoint, str(n), str(len(truth)), fast)
    relays = [start(RELAY, endpoint, into, out, str(size), fast, *at(into.split("/")[1]))
              for into, out, size in (("bench/hop1", "bench/hop2", tracks_size),
                                      ("bench/hop2", "bench/hop3", SETPOINT_BYTES))]
    try:
        assert origin.stdin is not None
        assert origin.stdout is not None
        origin.stdin.write("go\n")
        origin.stdin.flush()
        line = origin.stdout.readline()
        if not line.startswith("["):
            raise SystemExit(f"the three-hop relay failed: {line.strip()}")
        rtts = json.loads(line)
    finally:
        for child in (*relays, origin):
            child.communicate("")
    q = statistics.quantiles(rtts, n=100, method="inclusive")
    return Figure(n, len(rtts) / sum(rtts), statistics.median(rtts) * 1e3, q[98] * 1e3)


def mission(scenario: Scenario, label: str, lowlatency: bool | None = None,
            cpu: int | None = None, sockets: SocketKind = "auto") -> Figure:
    with tempfile.TemporaryDirectory() as logs:
        result = up(scenario, f"bench-{label}", log_dir=logs, status=None,
                    lowlatency=lowlatency, cpu=cpu, sockets=sockets)
        text = (Path(logs) / "world_sim.log").read_text()
    match = LINE.search(text)
    if match is None:
        raise SystemExit(f"no latency line in world_sim's log ({result.outcome}):\n{text}")
    frames, fps, median, p99, _, worst = match.groups()
    return Figure(int(frames), float(fps), float(median), float(p99), worst or "",
                  result.outcome)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--counts", type=int, nargs="+", default=[10, 100],
                   help="obstacle counts (default: 10 100)")
    p.add_argument("--pings", type=int, default=3000,
                   help="timed round trips of the relay floor (default: %(default)s)")
    p.add_argument("--realtime-frames", type=int, default=3000,
                   help="frames of the realtime x1 mission, at the first count only "
                        "(default: %(default)s, 5 min at dt = 0.1 s; 0 skips it)")
    p.add_argument("--lockstep-frames", type=int, default=2000,
                   help="frames of each lockstep mission (default: %(default)s)")
    p.add_argument("--repeat", type=int, default=1,
                   help="lockstep missions per count; each is a row (default: %(default)s)")
    p.add_argument("--transport", choices=["auto", "default", "lowlatency"], default="auto",
                   help="Zenoh transport of the floor and the missions: auto is what cosim "
                        f"up picks (lowlatency up to {LOWLATENCY_MAX_OBSTACLES} obstacles; "
                        "default: %(default)s)")
    p.add_argument("--cpu", choices=["auto", "none"], default="auto",
                   help="placement of the stack's (and the relay's) three processes: auto "
                        "is what cosim up does (lockstep: one CPU), none leaves them to "
                        "the scheduler (default: %(default)s)")
    p.add_argument("--sockets", choices=["auto", "unix", "tcp"], default="auto",
                   help="how the floor's and the missions' processes reach each other: auto "
                        "is what cosim up picks (Unix domain sockets for these peer runs), "
                        "tcp loopback TCP (default: %(default)s)")
    p.add_argument("--baseline", metavar="REF", default=None,
                   help="also run the missions on REF's code, alternating with this one "
                        "(on loopback TCP when REF's launcher had no Unix sockets)")
    p.add_argument("--rounds", type=int, default=1,
                   help="with --baseline: missions per side and count (default: 1)")
    p.add_argument("--csv", type=Path, default=None,
                   help="with --baseline: append figure, unit, old, new (the best mission of "
                        "each side) to this CSV, codec_speed.py's columns")
    args = p.parse_args()
    with sides(args.baseline) as trees:
        return run(args, trees)


def run(args: argparse.Namespace, trees: list[tuple[str, Path]]) -> int:

    def lowlatency(obstacles: int) -> bool:
        if args.transport == "auto":
            return obstacles <= LOWLATENCY_MAX_OBSTACLES
        return bool(args.transport == "lowlatency")

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, zenoh peers on loopback")
    print("| setup | frames | frames/s | round trip median (ms) | p99 (ms) | x floor | load |")
    print("|---|---|---|---|---|---|---|")
    best: dict[tuple[int, str], Figure] = {}
    rates: dict[tuple[int, str], list[float]] = {}
    floors: dict[int, Figure] = {}
    for n in args.counts:
        truth, tracks_size = frame_payloads(n)
        fast = lowlatency(n)
        cpu = stack_cpu(bench_scenario(n, "lockstep")) if args.cpu == "auto" else None
        unix = unix_sockets(cast(SocketKind, args.sockets), False, False)
        transport = ("lowlatency" if fast else "default transport") + (
            f", one CPU ({cpu})" if cpu is not None else "")
        floor = relay_floor(truth, tracks_size, args.pings, fast, cpu, unix)
        print(f"| floor: raw Zenoh 3-hop relay, {transport}, {'unix' if unix else 'tcp'}, "
              f"{len(truth)} / {tracks_size} / "
              f"{SETPOINT_BYTES} B | {floor.frames} | {floor.per_s:.0f} | "
              f"{floor.median_ms:.3f} | {floor.p99_ms:.3f} | 1 | {load()} |", flush=True)
        floors[n] = floor
        for k in range(args.repeat * max(1, args.rounds if args.baseline else 1)):
            for side, tree in trees:
                kind = sockets_of(tree, args.sockets)
                with code_of(tree):
                    got = mission(bench_scenario(n, "lockstep", args.lockstep_frames),
                                  f"ls{n}-{k}", fast, cpu, kind)
                on = "unix" if unix_sockets(kind, False, False) else "tcp"
                print(f"| {side}lockstep, {n} obstacles, {transport}, {on} | {got.frames} | "
                      f"{got.per_s:.0f} | {got.median_ms:.3f} | {got.p99_ms:.3f} | "
                      f"{got.median_ms / floor.median_ms:.1f} | {load()} |", flush=True)
                rates.setdefault((n, side), []).append(got.per_s)
                if (n, side) not in best or got.per_s > best[n, side].per_s:
                    best[n, side] = got
    if args.csv is not None and args.baseline is not None:
        write_rows(args.csv, args.baseline, trees, best, floors, rates)
    if args.realtime_frames > 0:
        n = args.counts[0]
        # the paper's planner: the straight line collides before frame 3,000 here
        # (in-process, seed 1 at frame 254); the avoiding planner reaches the goal
        scenario = with_overrides(bench_scenario(n, "realtime", args.realtime_frames),
                                  {"planner.name": "paper"})
        cpu = stack_cpu(scenario) if args.cpu == "auto" else None  # realtime: None
        got = mission(scenario, f"rt{n}", lowlatency(n), cpu, cast(SocketKind, args.sockets))
        transport = "lowlatency" if lowlatency(n) else "default transport"
        print(f"| realtime x1, {n} obstacles, paper planner, {transport} (truth -> setpoint) "
              f"| {got.frames} | "
              f"{got.per_s:.1f} | {got.median_ms:.3f} | {got.p99_ms:.3f} | - | {load()} |",
              flush=True)
        print(f"realtime mission: {got.outcome}; worst frames (ms@tick): {got.worst}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
