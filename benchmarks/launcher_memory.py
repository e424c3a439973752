"""Resident memory over time of a ``cosim up`` run: the launcher and each of its children.

Runs one mission through the real launcher (compose.run.launcher.up) in this process, in
a thread, and samples every ``--interval`` s the RSS (``/proc/<pid>/status`` VmRSS) of
this process (the launcher) and of every child it started. Writes a CSV (t, process,
rss_mib). With ``--tracemalloc`` it also prints the launcher's top allocation growth
(by source line) between the first frame and the end, to find what keeps growing.

    python benchmarks/launcher_memory.py [--obstacles 100] [--mode realtime]
        [--interval 1.0] [--out launcher_memory.csv] [--tracemalloc] [--set KEY=VALUE ...]

With ``--summary FILE --label NAME`` it appends one row per process (label, process,
RSS once the run is under way, at ``--settled`` s, RSS at the end, the growth between
them) to FILE; ``--from-csv`` summarises a CSV written earlier instead of running.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import threading
import time
import tracemalloc
from pathlib import Path
from typing import Any

from compose.run.launcher import UpResult, up
from protocol.overrides import apply_overrides
from protocol.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]


def rss_mib(pid: int) -> float | None:
    """VmRSS of ``pid`` in MiB, or None once it has gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def children_of(pid: int) -> dict[int, str]:
    """pid -> name (the ``-m`` module) of the processes whose parent is ``pid``."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            module = argv[argv.index(b"-m") + 1].decode() if b"-m" in argv else argv[0].decode()
            found[int(entry.name)] = module.split(".")[0]
    return found


def sample(rows: list[tuple[float, str, float]], started: float) -> None:
    now = time.monotonic() - started
    me = rss_mib(os.getpid())
    if me is not None:
        rows.append((now, "launcher", me))
    for pid, name in children_of(os.getpid()).items():
        rss = rss_mib(pid)
        if rss is not None:
            rows.append((now, name, rss))


def growth(first: tracemalloc.Snapshot, last: tracemalloc.Snapshot, top: int = 8) -> str:
    stats = last.compare_to(first, "lineno")[:top]
    return "\n".join(f"  {s.size_diff / 2**20:+7.2f} MiB {s.count_diff:+8d} blocks  "
                     f"{s.traceback[0].filename}:{s.traceback[0].lineno}" for s in stats)


def summarise(rows: list[tuple[float, str, float]], args: argparse.Namespace) -> None:
    """Append (label, process, rss_settled_mib, rss_end_mib, growth_mib, seconds) rows."""
    new = not Path(args.summary).exists()
    with open(args.summary, "a", newline="") as f:
        writer = csv.writer(f)
        if new:
            writer.writerow(["label", "process", "rss_settled_mib", "rss_end_mib",
                             "growth_mib", "seconds"])
        for name in sorted({n for _, n, _ in rows}):
            mine = [(t, rss) for t, n, rss in rows if n == name]
            start = next(((t, rss) for t, rss in mine if t >= args.settled), mine[0])
            end = mine[-1]
            writer.writerow([args.label, name, f"{start[1]:.1f}", f"{end[1]:.1f}",
                             f"{end[1] - start[1]:.1f}", f"{end[0] - start[0]:.0f}"])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default=str(ROOT / "compose" / "scenarios" / "paper.toml"),
                   help="scenario TOML (default: the paper's)")
    p.add_argument("--obstacles", type=int, default=100, help="obstacles.count (default: 100)")
    p.add_argument("--mode", choices=["lockstep", "realtime"], default="realtime",
                   help="timing.mode (default: realtime)")
    p.add_argument("--seed", type=int, default=1, help="scenario seed (default: 1)")
    p.add_argument("--interval", type=float, default=1.0, help="s between samples")
    p.add_argument("--out", default="launcher_memory.csv", help="CSV (t, process, rss_mib)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a scenario override, repeatable (e.g. map.width=200)")
    p.add_argument("--summary", help="append per-process growth rows to this CSV")
    p.add_argument("--label", default="run", help="the summary rows' label")
    p.add_argument("--settled", type=float, default=10.0,
                   help="s after the start from which growth is measured (default: 10)")
    p.add_argument("--from-csv", help="summarise this earlier CSV instead of running")
    p.add_argument("--tracemalloc", action="store_true",
                   help="print the launcher's allocation growth by source line")
    args = p.parse_args()
    if args.from_csv:
        with open(args.from_csv, newline="") as f:
            samples = [(float(r["t"]), r["process"], float(r["rss_mib"]))
                       for r in csv.DictReader(f)]
        summarise(samples, args)
        return 0
    scenario = apply_overrides(with_overrides(load_scenario(args.scenario), {
        "seed": args.seed, "obstacles.count": args.obstacles, "timing.mode": args.mode}),
        args.set)
    if args.tracemalloc:
        tracemalloc.start(1)
    done: dict[str, Any] = {}

    def run() -> None:
        done["result"] = up(scenario, f"memory-{os.getpid()}", status=None)

    thread = threading.Thread(target=run, daemon=True)
    started = time.monotonic()
    thread.start()
    rows: list[tuple[float, str, float]] = []
    first = last = None
    while thread.is_alive():
        sample(rows, started)
        if args.tracemalloc and len(children_of(os.getpid())) >= 3:
            last = tracemalloc.take_snapshot()  # while running: before up() decodes
            first = first or last
        thread.join(args.interval)
    with open(args.out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["t", "process", "rss_mib"])
        writer.writerows((f"{t:.1f}", name, f"{rss:.1f}") for t, name, rss in rows)
    if args.summary:
        summarise(rows, args)
    result: UpResult | None = done.get("result")
    print(f"{len(rows)} samples to {args.out}; outcome "
          f"{result.outcome if result else 'none'}, {len(result.collector.truths) if result else 0}"
          " frames")
    launcher = [rss for _, name, rss in rows if name == "launcher"]
    if launcher:
        print(f"launcher RSS {launcher[0]:.0f} -> {launcher[-1]:.0f} MiB "
              f"(peak {max(launcher):.0f})")
    if first is not None and last is not None:
        print("launcher allocation growth while the children ran:")
        print(growth(first, last))
    return 0 if result is not None else 1


if __name__ == "__main__":
    sys.exit(main())
