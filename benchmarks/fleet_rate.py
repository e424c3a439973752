"""Lockstep frames/s of a fleet as processes against the number of UGVs, and where the CPU goes.

For each fleet size N the same short episode runs twice: in-process
(compose.run.fleet_inprocess) and as processes (compose.run.fleet_up: world_sim, N
``ugv-planner --vehicle``, one ``uav-observer --vehicle``), in lockstep. The fleet is N
UGVs side by side, 2 m apart, each driving its own lane north among 10 dynamic
obstacles (a 20 m wide, 40 m high map, wider by 2 m a UGV beyond 10) with a time limit that ends
every robot's episode after :data:`FRAMES` frames, unless it collides first (a fixed
length, so every size is timed over the same frames); one drone hovers over the middle
and sees the whole map (one drone, so no fusers: the process count is N + 2). Frames/s
as processes is world_sim's episode (its ``starting`` log line to its ``outcome`` line)
over the frames it stepped.
While the processes run, every one's CPU time (``/proc/<pid>/stat``, user + system) is
sampled; the CPU each kind of process spent from frame 0 to the end, per frame, is
where the time goes. Each row also carries the 1-minute load average (the machine is
shared) and whether the process run's fleet digest equals the in-process one.

    nice -n 5 python benchmarks/fleet_rate.py [--ugvs 1 2 5 10 20] --out DIR
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
import threading
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

from baseline import write_csv  # benchmarks/ is the script's own folder

from compose.run.fleet_inprocess import run_fleet_episode
from compose.run.fleet_up import up_fleet
from protocol.scenario import Scenario, parse_scenario

KINDS = ("world_sim", "ugv_planner", "uav_observer")
_STAMP = r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3}) world_sim INFO "
TICK_SECONDS = os.sysconf("SC_CLK_TCK")
FRAMES = 150
"""Frames of each robot's episode (its time limit), collisions aside."""
LANE = 35.0
"""Metres north from each start to its goal: more than the episode lets a robot drive."""


def fleet_of(n: int, seed: int = 1) -> Scenario:
    """N UGVs in lanes 2 m apart, each LANE m north, on a map 40 m high and 20 m wide
    (2 m a UGV beyond 10), one drone over the middle seeing all of it."""
    width = max(20.0, 2.0 * n)
    lanes = [width / 2 + 2.0 * (i - (n - 1) / 2) for i in range(n)]
    ugvs = "".join(f'[[ugvs]]\nid = "u{i}"\nstart = [{x:.4f}, 2.0]\n'
                   f'goal = [{x:.4f}, {2.0 + LANE}]\n' for i, x in enumerate(lanes))
    return parse_scenario(f"""name = "fleet-rate-{n}"
seed = {seed}
[map]
width = {width}
height = 40.0
timeout_per_metre = {FRAMES * 0.1 / LANE}
[obstacles]
count = 10
[planner]
name = "sampling"
[sensor]
perception = "tracker"
sensing_radius = {max(width / 2, 20.0) + 5.0}
{ugvs}
[[uavs]]
id = "over"
hover_point = [{width / 2}, 20.0]
""")


class CpuSampler:
    """CPU seconds of every process of one run (``--run NAME`` on its command line),
    sampled until stopped; the baseline is taken when world_sim starts frame 0."""

    def __init__(self, run: str, log_dir: Path) -> None:
        self.run, self.log = run, log_dir / "world_sim.log"
        self.last: dict[int, tuple[str, float]] = {}
        self.base: dict[int, float] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def __enter__(self) -> CpuSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _loop(self) -> None:
        while not self._stop.wait(0.05):
            for pid, kind, cpu in self._sample():
                self.last[pid] = (kind, cpu)
            if self.base is None and self.log.exists() and " starting " in self.log.read_text():
                self.base = {pid: cpu for pid, (_, cpu) in self.last.items()}

    def _sample(self) -> list[tuple[int, str, float]]:
        out = []
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                argv = (entry / "cmdline").read_bytes().split(b"\0")
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if b"--run" not in argv or argv[argv.index(b"--run") + 1].decode() != self.run:
                continue
            module = next((a.decode() for a in argv if a.endswith(b".process")), "")
            kind = next((k for k in KINDS if module.startswith(k)), "other")
            out.append((int(entry.name), kind, (int(fields[11]) + int(fields[12]))
                        / TICK_SECONDS))
        return out

    def by_kind(self) -> dict[str, float]:
        """CPU seconds per kind of process from frame 0 to the last sample."""
        base = self.base or {}
        totals = dict.fromkeys(KINDS, 0.0)
        for pid, (kind, cpu) in self.last.items():
            if kind in totals:
                totals[kind] += cpu - base.get(pid, 0.0)
        return totals


def episode_seconds(log: str) -> float:
    """world_sim's episode in wall seconds: its ``starting`` line to its ``outcome`` line."""
    stamps = {}
    for word in ("starting", "outcome"):
        match = re.search(_STAMP + word, log, re.MULTILINE)
        if match is None:
            raise RuntimeError(f"world_sim.log has no {word!r} line")
        stamps[word] = datetime.strptime(match.group(1), "%Y-%m-%d %H:%M:%S,%f")
    return (stamps["outcome"] - stamps["starting"]).total_seconds()


def measure(n: int) -> dict[str, object]:
    scenario = fleet_of(n)
    t0 = time.perf_counter()
    twin = run_fleet_episode(scenario)
    inprocess = time.perf_counter() - t0
    run = f"rate-{n}-{os.getpid()}"
    with tempfile.TemporaryDirectory(prefix="fleet-rate-") as logs:
        with CpuSampler(run, Path(logs)) as cpu:
            result = up_fleet(scenario, run, log_dir=logs, status=None)
        seconds = episode_seconds((Path(logs) / "world_sim.log").read_text())
        spent = cpu.by_kind()
    frames = twin.ticks
    row: dict[str, object] = {
        "ugvs": n, "processes": n + 2, "frames": frames, "outcome": result.outcome,
        "frames_per_s": round(frames / seconds, 2),
        "inprocess_frames_per_s": round(frames / inprocess, 2),
        "same_digest": int(result.digest == twin.trajectory)}
    for kind in KINDS:
        row[f"{kind}_cpu_ms_per_frame"] = round(1e3 * spent[kind] / frames, 2)
    row["load_1min"] = round(os.getloadavg()[0], 2)
    return row


def figure(rows: Sequence[dict[str, object]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [int(str(r["ugvs"])) for r in rows]
    fig, (rate, cpu) = plt.subplots(1, 2, figsize=(10, 3.8))
    rate.plot(n, [float(str(r["frames_per_s"])) for r in rows], "o-", label="processes")
    rate.plot(n, [float(str(r["inprocess_frames_per_s"])) for r in rows], "s--",
              label="in-process")
    rate.set_xlabel("UGVs")
    rate.set_ylabel("lockstep frames/s")
    rate.set_yscale("log")
    rate.legend()
    bottom = [0.0] * len(rows)
    for kind in KINDS:
        ms = [float(str(r[f"{kind}_cpu_ms_per_frame"])) for r in rows]
        cpu.bar([str(x) for x in n], ms, bottom=bottom, label=kind)
        bottom = [b + m for b, m in zip(bottom, ms, strict=True)]
    cpu.set_xlabel("UGVs")
    cpu.set_ylabel("CPU ms per frame (processes)")
    cpu.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ugvs", type=int, nargs="+", default=[1, 2, 5, 10, 20],
                   help="fleet sizes to measure, in UGVs (default: 1 2 5 10 20)")
    p.add_argument("--out", type=Path, required=True, help="study folder for the CSV and PNG")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    run_fleet_episode(fleet_of(1))  # imports and first calls out of the first timing
    rows = []
    for n in args.ugvs:
        rows.append(measure(n))
        print(rows[-1], flush=True)
    write_csv(args.out / "fleet-rate.csv", rows)
    figure(rows, args.out / "fleet-rate.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
