"""The ROS 2 bridge's cost per frame, and lockstep frames/s with and without it.

Per frame: the bridge's work for one frame of a recorded in-process episode (tracker
perception) at each obstacle count: the conversions of ``ros2_bridge.convert`` alone, then
conversions plus the DDS writes of /clock, /tf, /ugv/odom, /uav/pose, /uav/tracks and
/ugv/plan to one matched reliable reader in another process (CDR serialisation included).
Lockstep: missions as real processes (``compose.run.launcher.up``), world_sim's own
``frames_per_s``, with and without ``ros2=[...]`` (the bridge as a listener, one reader).
DDS is pinned to loopback (CYCLONEDDS_URI). Results go to ``--out`` as CSV + manifest.

    python benchmarks/ros2_bridge_cost.py [--counts 10 100] [--seeds 1 2]

(not ``ros2_bridge.py``: run as a script, that name would shadow the package.)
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
import time
from pathlib import Path
from typing import Any

from compose.run.inprocess import run_episode
from compose.run.launcher import up
from protocol.scenario import Scenario, load_scenario, with_overrides
from ros2_bridge.convert import (
    clock_of,
    detections_of,
    odometry_of,
    path_of,
    transforms_of,
    uav_pose_of,
)
from ros2_bridge.topics import PUBLISHED

ROOT = Path(__file__).resolve().parent.parent
DOMAIN = 211
LOOPBACK = """<CycloneDDS><Domain Id="any"><General><Interfaces>
<NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast></General>
<Discovery><Peers><Peer address="127.0.0.1"/></Peers><ParticipantIndex>auto</ParticipantIndex>
<MaxAutoParticipantIndex>50</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>"""
READER = """
import sys, time
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from ros2_bridge.topics import PUBLISHED
dp = DomainParticipant(int(sys.argv[1]))
qos = Qos(Policy.Reliability.Reliable(100_000_000), Policy.History.KeepLast(1000))
readers = [DataReader(dp, Topic(dp, t.dds, t.type), qos=qos) for t in PUBLISHED.values()]
print("ready", flush=True)
while sys.stdin.readline():
    pass
"""
MATCHED = [n for n in PUBLISHED if n != "/tf_static"]


def frames_of(scenario: Scenario) -> list[tuple[Any, Any, Any]]:
    """(truth, tracks, plan) of every frame of the in-process episode."""
    rec = run_episode(scenario, record=True).recording
    assert rec is not None
    return list(zip(rec.truths, rec.tracks, rec.plans, strict=False))


def convert(scenario: Scenario, frame: tuple[Any, Any, Any]) -> list[tuple[str, Any]]:
    truth, tracks, plan = frame
    return [("/clock", clock_of(truth)), ("/tf", transforms_of(truth)),
            ("/ugv/odom", odometry_of(truth)), ("/uav/pose", uav_pose_of(truth)),
            ("/uav/tracks", detections_of(tracks)),
            ("/ugv/plan", path_of(plan, scenario.waypoints))]


def per_frame(scenario: Scenario, write: bool) -> list[float]:
    """Microseconds per frame of the bridge's work (with the DDS writes when ``write``)."""
    from ros2_bridge.shell.dds import DdsSide

    frames = frames_of(scenario)
    dds = DdsSide(DOMAIN, command=False) if write else None
    reader = None
    if dds is not None:
        reader = subprocess.Popen([sys.executable, "-c", READER, str(DOMAIN)], text=True,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        ready(reader)
        if not dds.wait_matched(MATCHED, 1, 30.0, lambda: False):
            raise SystemExit("the reader process did not match")
    times = []
    for _ in range(3):
        for frame in frames:
            t0 = time.perf_counter()
            for name, sample in convert(scenario, frame):
                if dds is not None:
                    dds.write(name, sample)
            times.append((time.perf_counter() - t0) * 1e6)
    if reader is not None:
        reader.communicate("")
    return times


def ready(reader: subprocess.Popen[str]) -> None:
    if reader.stdout is None or reader.stdout.readline().strip() != "ready":
        raise SystemExit("the reader process did not start")


def lockstep_rate(scenario: Scenario, bridge: bool) -> float:
    """world_sim's frames/s of one lockstep mission as processes."""
    with tempfile.TemporaryDirectory() as logs:
        ros2 = ["--domain", str(DOMAIN), "--wait-readers", "1"] if bridge else None
        reader = None
        if bridge:
            reader = subprocess.Popen([sys.executable, "-c", READER, str(DOMAIN)], text=True,
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE)
            ready(reader)
        try:
            up(scenario, f"bench-ros2-{os.getpid()}-{time.monotonic_ns()}", status=None,
               log_dir=logs, ros2=ros2)
        finally:
            if reader is not None:
                reader.communicate("")
        text = (Path(logs) / "world_sim.log").read_text()
    match = re.search(r"frames_per_s=([0-9.]+)", text)
    return float(match.group(1)) if match else float("nan")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--counts", type=int, nargs="+", default=[10, 100],
                   help="obstacle counts (default: %(default)s)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2],
                   help="seeds of the lockstep missions, per count and setting "
                        "(default: %(default)s)")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "ros2-bridge",
                   help="folder of results.csv and run.json, the machine and its load "
                        "(default: %(default)s)")
    args = p.parse_args()
    uri = Path(tempfile.mkdtemp()) / "cyclonedds.xml"
    uri.write_text(LOOPBACK)
    os.environ["CYCLONEDDS_URI"] = uri.as_uri()
    base = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
    rows = []
    for count in args.counts:
        scenario = with_overrides(base, {"obstacles.count": count,
                                         "sensor.perception": "tracker"})
        for what, write in (("convert_us", False), ("convert_write_us", True)):
            times = per_frame(scenario, write)
            rows.append({"obstacles": count, "measure": what, "seed": scenario.seed,
                         "median": statistics.median(times),
                         "p90": statistics.quantiles(times, n=10)[-1], "n": len(times)})
            print(rows[-1], flush=True)
        for bridge in (False, True):
            rates = [lockstep_rate(with_overrides(scenario, {"seed": s}), bridge)
                     for s in args.seeds]
            rows.append({"obstacles": count, "measure": "lockstep_frames_per_s"
                         + ("_with_bridge" if bridge else ""), "seed": args.seeds,
                         "median": statistics.median(rates), "p90": max(rates),
                         "n": len(rates)})
            print(rows[-1], flush=True)
    write_results(args.out, rows)


def write_results(out: Path, rows: list[dict[str, Any]]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with (out / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], text=True,
                            capture_output=True, check=False).stdout.strip()
    (out / "run.json").write_text(json.dumps({
        "command": "python benchmarks/ros2_bridge_cost.py " + " ".join(sys.argv[1:]),
        "commit": commit, "cpus": os.cpu_count(), "python": platform.python_version(),
        "load_average_1min": os.getloadavg()[0],
        "columns": "median / p90 over frames (us) or over seeds (frames/s, p90 = max)"},
        indent=2) + "\n")


if __name__ == "__main__":
    main()
