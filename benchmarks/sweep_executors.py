"""Episodes per second of one sweep grid: local worker processes vs a dask LocalCluster.

The same grid (5 obstacles, tracker, a lossy track link on half the cells) runs with
``--executor local`` and ``--executor dask`` (a LocalCluster of the same number of
single-threaded workers, started inside the timing, as ``cosim sweep`` does), and the
two episodes.csv are compared byte for byte.

    python benchmarks/sweep_executors.py --trials 50 --workers 2
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

from compose.study.sweep import Grid, run_sweep
from protocol.scenario import load_scenario, with_overrides

SCENARIO = Path(__file__).resolve().parent.parent / "compose" / "scenarios" / "paper.toml"
GRID = Grid((("obstacles.count", (3, 5)), ("links.tracks.loss", (0.0, 0.2))))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=50,
                   help="episodes per cell (default: %(default)s)")
    p.add_argument("--workers", type=int, default=2,
                   help="worker processes of each executor (default: %(default)s)")
    args = p.parse_args()
    base = with_overrides(load_scenario(SCENARIO), {"sensor.perception": "tracker"})
    episodes = len(list(GRID.cells())) * args.trials
    print(f"{platform.machine()}, Python {platform.python_version()}: {episodes} episodes, "
          f"{args.workers} workers")
    outputs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for executor in ("local", "dask"):
            out = Path(tmp) / executor
            start = time.perf_counter()
            run_sweep(base, GRID, args.trials, out, args.workers, executor=executor)
            wall = time.perf_counter() - start
            outputs[executor] = (out / "episodes.csv").read_bytes()
            print(f"| {executor} | {wall:.1f} s | {episodes / wall:.1f} episodes/s |")
    print("episodes.csv identical:", outputs["local"] == outputs["dask"])


if __name__ == "__main__":
    main()
