"""The asv history as a table: one row per commit and tracked figure, and its figure.

Reads asv's results (``benchmarks/asv_results/<machine>/<commit>-<env>.json``, written
by ``asv run``; see asv.conf.json) and the suite's units (``benchmarks.json``), orders
the commits along ``git rev-list --topo-order`` of ``--ref``, and writes a CSV of the
tracked figures (timings in µs), a CSV of each commit's figures more than 20 % worse
than at the commit before (``asv-steps.csv``), and a figure of the headline figures
relative to the oldest commit. ``benchmarks/asv_regressions.py`` compares two commits
of the same results.

    python benchmarks/asv_history.py --out docs/results/asv [--ref HEAD]
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "asv_results"
HEADLINE = {
    "lockstep frames/s (10 obstacles)": ("cosim.Lockstep.track_frames_per_s", ""),
    "decode track list (10)": ("cosim.Codec.time_decode", "TrackList, 10"),
    "decode truth (10)": ("cosim.Codec.time_decode", "WorldTruth, 10"),
    "parse drone pose": ("cosim.MavlinkHot.time_parse_pose", ""),
    "parse setpoint": ("cosim.MavlinkHot.time_parse_setpoint", ""),
    "pack setpoint": ("cosim.MavlinkHot.time_pack_setpoint", ""),
    "tracker update (100)": ("cosim.TrackerUpdate.track_update_median", "100"),
    "sweep episodes/s (ideal)": ("cosim.Sweep.track_episodes_per_s", "ideal"),
    "sampling planner (kinematic)": ("cosim.PlannerFrame.track_plan_median",
                                     "sampling, kinematic"),
}
"""Label -> (benchmark, parameters) of the lines in the figure."""
HIGHER_IS_BETTER = ("frames/s", "episodes/s")


@dataclass(frozen=True)
class Row:
    order: int
    commit: str
    date: str
    benchmark: str
    params: str
    value: float
    unit: str

    @property
    def key(self) -> tuple[str, str]:
        return self.benchmark, self.params

    @property
    def higher_is_better(self) -> bool:
        return self.unit in HIGHER_IS_BETTER


def history(ref: str) -> list[str]:
    """Every commit ``ref`` reaches, newest first, a merged branch's commits just before
    its merge (``--topo-order``): a branch's measured commits stay in the history once
    it is merged, where ``--first-parent`` would drop them."""
    done = subprocess.run(["git", "-C", str(ROOT), "rev-list", "--topo-order", ref],
                          check=True, capture_output=True, text=True)
    return done.stdout.split()


def read(results: Path = RESULTS, ref: str = "HEAD") -> list[Row]:
    """Every figure of every commit with results, oldest commit first."""
    units = {name: b.get("unit", "") for name, b in json.loads(
        (results / "benchmarks.json").read_text()).items() if isinstance(b, dict)}
    order = {c: i for i, c in enumerate(reversed(history(ref)))}
    rows = []
    for path in sorted(results.glob("*/*.json")):
        if path.name == "machine.json":
            continue
        data = json.loads(path.read_text())
        commit = data["commit_hash"]
        if commit not in order:
            continue
        columns = data["result_columns"]
        for name, entry in data["results"].items():
            got = dict(zip(columns, entry, strict=False))
            values, params = got.get("result"), got.get("params") or []
            if values is None:
                continue
            unit = units.get(name, "")
            scale, unit = (1e6, "us") if unit == "seconds" else (1.0, unit)
            combos = list(itertools.product(*params)) if params else [()]
            for combo, value in zip(combos, values, strict=True):
                if value is None or (isinstance(value, float) and math.isnan(value)):
                    continue
                label = ", ".join(str(p).strip("'") for p in combo)
                rows.append(Row(order[commit], commit, str(data.get("date", "")), name, label,
                                float(value) * scale, unit))
    return sorted(rows, key=lambda r: (r.order, r.benchmark, r.params))


def worse_by(old: Row, new: Row) -> float:
    """How much worse ``new`` is than ``old``, as a fraction (negative: better)."""
    if old.higher_is_better:
        return old.value / new.value - 1.0 if new.value > 0 else float("inf")
    return new.value / old.value - 1.0 if old.value > 0 else 0.0


def regressions(rows: list[Row], old: str, new: str, threshold: float
                ) -> list[tuple[Row, Row, float]]:
    before = {r.key: r for r in rows if r.commit == old}
    found = []
    for r in rows:
        if r.commit == new and r.key in before:
            worse = worse_by(before[r.key], r)
            if worse > threshold:
                found.append((before[r.key], r, worse))
    return found


def write_csv(rows: list[Row], path: Path) -> None:
    with path.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["order", "commit", "benchmark", "params", "value", "unit"])
        for r in rows:
            out.writerow([r.order, r.commit[:8], r.benchmark.removeprefix("cosim."),
                          r.params, f"{r.value:.6g}", r.unit])


def write_steps(rows: list[Row], path: Path, threshold: float) -> int:
    """Each commit's figures more than ``threshold`` worse than at the commit before."""
    commits = list(dict.fromkeys(r.commit for r in rows))
    count = 0
    with path.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["commit", "before", "benchmark", "params", "old", "new", "unit",
                      "worse_pct"])
        for old, new in zip(commits, commits[1:], strict=False):
            for a, b, worse in regressions(rows, old, new, threshold):
                count += 1
                out.writerow([new[:8], old[:8], b.benchmark.removeprefix("cosim."), b.params,
                              f"{a.value:.4g}", f"{b.value:.4g}", b.unit, f"{worse * 100:.0f}"])
    return count


def plot(rows: list[Row], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    commits = sorted({(r.order, r.commit) for r in rows})
    at = {c: i for i, (_, c) in enumerate(commits)}
    fig, ax = plt.subplots(figsize=(10, 5.5))
    for label, key in HEADLINE.items():
        line = [r for r in rows if r.key == key]
        if not line:
            continue
        base = line[0].value
        ax.plot([at[r.commit] for r in line], [r.value / base for r in line], marker="o",
                label=f"{label} ({'higher' if line[0].higher_is_better else 'lower'} "
                      "is better)")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xticks(range(len(commits)), [c[:7] for _, c in commits], rotation=60,
                  fontsize=8)
    ax.set_ylabel("figure / the oldest commit's")
    ax.set_xlabel("commit (history of main, oldest left)")
    ax.set_yscale("log")
    ax.legend(fontsize=7, loc="best")
    ax.set_title("Tracked figures per commit (asv)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="folder for the CSV and figure")
    p.add_argument("--ref", default="HEAD", help="history to follow (default: HEAD)")
    p.add_argument("--results", type=Path, default=RESULTS, help="asv's results_dir")
    p.add_argument("--threshold", type=float, default=0.2,
                   help="fraction worse that is a step in asv-steps.csv (default: %(default)s)")
    args = p.parse_args()
    rows = read(args.results, args.ref)
    if not rows:
        print(f"--results: no asv results for {args.ref}'s history in {args.results}",
              file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "asv-history.csv")
    steps = write_steps(rows, args.out / "asv-steps.csv", args.threshold)
    plot(rows, args.out / "asv-history.png")
    print(f"{len(rows)} figures of {len({r.commit for r in rows})} commits, {steps} steps "
          f"worse than {args.threshold:.0%} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
