"""How cost grows with the world: in-process frames per second and tracker time per frame
at 10, 100, 1,000 and 10,000 obstacles, the map grown to keep the paper's density.

Density stays at 10 obstacles per 100 m² (the paper's 10 x 10 m with 10 obstacles), so
the map side is sqrt(10 n) m; the UGV drives its diagonal. For the tracker the drone's
circular footprint covers the whole map, so every obstacle is tracked. Each count runs
seeded episodes until ``--frames`` frames are timed (or ``--budget`` seconds pass, then
the count reports what it managed). The exponent b of time per frame ~ n^b is a
least-squares fit on log axes. Numbers go to the README, never into tests.

    python benchmarks/scaling.py --counts 10 100 1000 10000 --plot docs/results/scaling.png
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from compose.inprocess import run_episode
from protocol.scenario import Scenario, load_scenario, with_overrides

PAPER = Path(__file__).resolve().parent.parent / "compose" / "scenarios" / "paper.toml"


def grown(n: int, perception: str, seed: int) -> Scenario:
    """The paper scenario with ``n`` obstacles on a map grown to keep its density."""
    side = math.sqrt(10.0 * n)
    return with_overrides(load_scenario(PAPER), {
        "seed": seed, "obstacles.count": n, "map.width": side, "map.height": side,
        "waypoints": [[side, side]], "uav.hover_point": [side / 2, side / 2],
        "sensor.perception": perception, "sensor.sensing_radius": side / math.sqrt(2) + 1.0})


def measure(n: int, perception: str, frames: int, budget: float) -> tuple[float, float, int]:
    """(wall s per frame, observer s per frame, frames) over seeded episodes of ``n``."""
    done = seed = 0
    wall = observe = 0.0
    start = time.perf_counter()
    while done < frames and time.perf_counter() - start < budget:
        seed += 1
        t0 = time.perf_counter()
        result = run_episode(grown(n, perception, seed))
        wall += time.perf_counter() - t0
        observe += result.observer_time * result.ticks
        done += result.ticks
    return wall / done, observe / done, done


def exponent(counts: list[int], seconds: list[float]) -> float:
    """b of seconds ~ a n^b (least squares on log-log)."""
    return float(np.polyfit(np.log(counts), np.log(seconds), 1)[0])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--counts", type=int, nargs="+", default=[10, 100, 1000, 10000])
    p.add_argument("--frames", type=int, default=300, help="timed frames per count")
    p.add_argument("--budget", type=float, default=120.0, help="seconds per count at most")
    p.add_argument("--tracker-max", type=int, default=1000,
                   help="skip the tracker above this count (default: %(default)s), to keep "
                        "the run short: an episode at 10,000 obstacles is ~2,000 frames")
    p.add_argument("--plot", help="write the log-log figure here (PNG)")
    args = p.parse_args()
    rows = []
    print("| obstacles | map (m) | in-process frames/s (ideal) | frames/s (tracker) | "
          "tracker ms/frame | frames timed (ideal, tracker) |")
    print("|---|---|---|---|---|---|")
    for n in args.counts:
        ideal, _, f_ideal = measure(n, "ideal", args.frames, args.budget)
        tracked = tracker = math.nan
        f_tracked = 0
        if n <= args.tracker_max:
            tracked, tracker, f_tracked = measure(n, "tracker", args.frames, args.budget)
        rows.append((n, ideal, tracked, tracker))
        print(f"| {n} | {math.sqrt(10 * n):.0f} | {1 / ideal:,.0f} | {1 / tracked:,.1f} | "
              f"{1e3 * tracker:.2f} | {f_ideal}, {f_tracked} |", flush=True)
    fits = {}
    for i, name in ((1, "in-process frame, ideal"), (2, "in-process frame, tracker"),
                    (3, "tracker update")):
        kept = [(r[0], r[i]) for r in rows if math.isfinite(r[i])]
        fits[name] = exponent([k[0] for k in kept], [k[1] for k in kept])
    for name, b in fits.items():
        print(f"{name}: time per frame ~ n^{b:.2f}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4.5))
        counts = [r[0] for r in rows]
        for i, name in ((1, "in-process frame, ideal"), (2, "in-process frame, tracker"),
                        (3, "tracker update")):
            kept = [(r[0], 1e3 * r[i]) for r in rows if math.isfinite(r[i])]
            ax.loglog([k[0] for k in kept], [k[1] for k in kept], "o-",
                      label=f"{name} (n^{fits[name]:.2f})")
        ax.loglog(counts, [1e3 * rows[0][1] * c / counts[0] for c in counts], "k:",
                  label="linear from the first point")
        ax.set(xlabel="obstacles (density kept)", ylabel="ms per frame",
               title="Cost per frame as the world grows")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"plot written to {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
