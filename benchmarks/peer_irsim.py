"""A peer side by side: episodes per second of IR-SIM and of this project's in-process runner.

The same episode shape in both, in the same run: a 10 x 10 m world, ``n`` circular
obstacles of radius 0.25 m moving at up to 2 m/s, one robot of radius 0.25 m driving
from corner to corner at up to 2 m/s, dt = 0.1 s, headless, no plotting, no recording.
An episode ends at the goal, at a collision or at the paper scenario's time limit
(3 s per metre of path). IR-SIM (``pip install -e ".[bench]"``) runs its omnidirectional
robot with the ``dash`` behaviour (straight to the goal) among obstacles that wander
to random goals; each episode builds its environment from the YAML with its own seed,
as ``run_episode`` builds its world from the scenario; one untimed episode
warms each up. This project runs
``compose.run.inprocess.run_episode`` on the paper scenario with its avoiding planner
(``paper``) and, as the like-for-like of ``dash``, with ``straight``.

    python benchmarks/peer_irsim.py [--counts 10 50] [--episodes 30]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from compose.run.inprocess import run_episode
from protocol.scenario import load_scenario, with_overrides

PAPER = Path(__file__).resolve().parent.parent / "compose" / "scenarios" / "paper.toml"
WORLD = """world:
  height: 10
  width: 10
  step_time: {dt}
  sample_time: {dt}
  collision_mode: 'stop'
  control_mode: 'auto'
robot:
  - kinematics: {{name: 'omni'}}
    shape: {{name: 'circle', radius: 0.25}}
    state: [0.0, 0.0, 0]
    goal: [10.0, 10.0, 0]
    goal_threshold: 0.25
    vel_max: [2, 2]
    vel_min: [-2, -2]
    behavior: {{name: 'dash'}}
obstacle:
  - number: {n}
    distribution: {{name: 'random', range_low: [1, 1, -3.14], range_high: [9, 9, 3.14]}}
    kinematics: {{name: 'omni'}}
    shape: {{name: 'circle', radius: 0.25}}
    vel_max: [2, 2]
    vel_min: [-2, -2]
    acce: [2, 2]
    behavior: {{name: 'dash', wander: True, range_low: [0, 0, -3.14],
               range_high: [10, 10, 3.14]}}
"""


@dataclass(frozen=True)
class Rate:
    episodes: int
    steps: int
    seconds: float

    @property
    def per_s(self) -> float:
        return self.episodes / self.seconds


def load() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def irsim_episodes(n: int, episodes: int, max_steps: int, dt: float) -> Rate:
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        with contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):
            import irsim  # it reports the GUI backends it could not load
    except ImportError:
        raise SystemExit('IR-SIM is not installed: pip install -e ".[bench]"') from None
    with tempfile.TemporaryDirectory() as folder:
        world = Path(folder) / "peer.yaml"
        world.write_text(WORLD.format(n=n, dt=dt))
        steps = 0
        for seed in range(episodes + 1):  # seed 0: an untimed warm-up
            if seed == 1:
                steps, start = 0, time.perf_counter()
            env: Any = irsim.make(str(world), headless=True, log_level="ERROR", seed=seed)
            for _ in range(max_steps):
                env.step()
                steps += 1
                if env.done():
                    break
            env.end()
        return Rate(episodes, steps, time.perf_counter() - start)


def our_episodes(n: int, episodes: int, planner: str) -> Rate:
    base = with_overrides(load_scenario(PAPER), {"obstacles.count": n,
                                                 "planner.name": planner})
    run_episode(with_overrides(base, {"seed": 0}))  # an untimed warm-up
    steps = 0
    start = time.perf_counter()
    for seed in range(1, episodes + 1):
        steps += run_episode(with_overrides(base, {"seed": seed})).ticks
    return Rate(episodes, steps, time.perf_counter() - start)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--counts", type=int, nargs="+", default=[10, 50],
                   help="obstacle counts (default: 10 50)")
    p.add_argument("--episodes", type=int, default=30,
                   help="seeded episodes per simulator and count (default: %(default)s)")
    args = p.parse_args()
    paper = load_scenario(PAPER)
    max_steps = round(paper.timeout / paper.map.dt)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}; {args.episodes} episodes per row, at most "
          f"{max_steps} steps each")
    print("| obstacles | simulator | episodes/s | steps/s | mean steps | ours / IR-SIM "
          "(episodes/s) | load |")
    print("|---|---|---|---|---|---|---|")
    for n in args.counts:
        peer = irsim_episodes(n, args.episodes, max_steps, paper.map.dt)
        rows = [("IR-SIM 2.x, dash robot", peer, "1")]
        for planner in ("paper", "straight"):
            ours = our_episodes(n, args.episodes, planner)
            rows.append((f"this project in-process, {planner} planner", ours,
                         f"{ours.per_s / peer.per_s:.1f}"))
        for name, rate, ratio in rows:
            print(f"| {n} | {name} | {rate.per_s:.1f} | {rate.steps / rate.seconds:,.0f} | "
                  f"{rate.steps / rate.episodes:.0f} | {ratio} | {load()} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
