"""The lockstep stack's CPU per frame, per process, over loopback TCP and Unix sockets.

A lockstep mission of ``cosim up`` on one CPU keeps that CPU busy all the time: its
frame rate is the inverse of the CPU the three processes spend per frame, and that CPU
is a steadier figure than frames/s on a machine shared with other jobs. This runs
lockstep missions (``lockstep_rate.py``'s: 10 obstacles, the straight-line planner, the
stack on one CPU) alternating the socket kinds, samples each child's CPU time
(``/proc/<pid>/stat``, Linux) every 0.2 s and reports, per mission, frames/s and each
process's CPU per frame over the steady middle of the mission (40-90 % of its samples).

    python benchmarks/stack_cpu.py [--rounds 5] [--frames 6000] [--csv OUT.csv]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time
from pathlib import Path
from typing import cast

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline import write_csv  # noqa: E402
from lockstep_rate import bench_scenario, load, mission  # noqa: E402

from compose.run.launcher import stack_cpu  # noqa: E402
from compose.run.local_sockets import SocketKind  # noqa: E402

PROCESSES = ("world_sim", "uav_observer", "ugv_planner")
TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def children_cpu() -> dict[str, float]:
    """CPU seconds so far of this process's children that are the stack's processes."""
    me, got = os.getpid(), {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            if int(stat[1]) != me:
                continue
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        name = argv[argv.index(b"-m") + 1].decode().split(".")[0] if b"-m" in argv else ""
        if name in PROCESSES:
            got[name] = (int(stat[11]) + int(stat[12])) / TICKS
    return got


def measured(sockets: SocketKind, frames: int, label: str) -> dict[str, float]:
    """One mission: frames/s and each process's CPU us per frame in its steady middle."""
    samples: list[tuple[float, dict[str, float]]] = []
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            samples.append((time.monotonic(), children_cpu()))
            done.wait(0.2)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    scenario = bench_scenario(10, "lockstep", frames)
    figure = mission(scenario, label, True, stack_cpu(scenario), sockets)
    done.set()
    sampler.join()
    full = [(t, cpu) for t, cpu in samples if set(cpu) == set(PROCESSES)]
    if len(full) < 10:
        raise SystemExit(f"{label}: too few samples of the stack ({len(full)}); more --frames")
    (t0, a), (t1, b) = full[int(len(full) * 0.4)], full[int(len(full) * 0.9)]
    span = figure.per_s * (t1 - t0)
    row = {"frames_per_s": figure.per_s}
    for name in PROCESSES:
        row[f"{name}_us"] = (b[name] - a[name]) / span * 1e6
    row["stack_us"] = sum(row[f"{name}_us"] for name in PROCESSES)
    return row


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5,
                   help="missions per socket kind, alternating (default: %(default)s)")
    p.add_argument("--frames", type=int, default=6000,
                   help="frames of each mission (default: %(default)s)")
    p.add_argument("--sockets", nargs="+", default=["tcp", "unix"], choices=["tcp", "unix"],
                   help="the socket kinds to alternate (default: tcp unix)")
    p.add_argument("--csv", type=Path, default=None, help="write one row per mission here")
    args = p.parse_args()
    if not Path("/proc/self/stat").exists():
        raise SystemExit("stack_cpu.py reads /proc: Linux only")
    rows: list[dict[str, object]] = []
    print("| sockets | mission | frames/s | world_sim | uav_observer | ugv_planner | stack "
          "(us/frame) | load |\n|---|---|---|---|---|---|---|---|")
    for k in range(args.rounds):
        kinds = args.sockets if k % 2 == 0 else args.sockets[::-1]
        for kind in kinds:
            got = measured(cast(SocketKind, kind), args.frames, f"cpu{k}{kind}")
            rows.append({"sockets": kind, "mission": k, **{key: round(v, 1)
                                                          for key, v in got.items()},
                         "load": load()})
            print(f"| {kind} | {k} | {got['frames_per_s']:.0f} | " + " | ".join(
                f"{got[f'{n}_us']:.0f}" for n in (*PROCESSES, "stack")) + f" | {load()} |",
                flush=True)
    for kind in args.sockets:
        mine = [r for r in rows if r["sockets"] == kind]
        print(f"{kind}: median {statistics.median(float(str(r['frames_per_s'])) for r in mine):.0f}"
              f" frames/s, {statistics.median(float(str(r['stack_us'])) for r in mine):.0f} "
              "us of CPU a frame")
    if args.csv is not None:
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
