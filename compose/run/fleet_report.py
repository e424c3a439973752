"""A fleet sweep's per-vehicle and fleet figures, from its ``episodes.csv``.

``python -m compose.run.fleet_report OUT [PREFIX]`` reads ``OUT/episodes.csv`` (a
``cosim sweep`` of a fleet scenario) and writes ``OUT/PREFIX-vehicles.csv`` (per UGV: the
share of trials it reached its goal, hit an obstacle, the terrain, another robot, or ran
out of time, and its mean time to goal), ``OUT/PREFIX-outcomes.csv`` (the all-reached share
with its 95 % Wilson interval, the trials with a robot–robot or an obstacle collision,
the mean makespan) and ``OUT/PREFIX.png`` (the per-UGV outcome shares, stacked).

:func:`outcome_lines` prints one fleet episode's outcome (``cosim up`` of a fleet): the
fleet's line (all reached, first collision, makespan), then one line per UGV.
"""

from __future__ import annotations

import csv
import math
import statistics
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from compose.study.stats import wilson_interval

__all__ = ["VehicleEnd", "fleet_table", "main", "outcome_lines", "vehicle_table"]

ENDS = ("reached", "obstacle", "terrain", "robot", "collision", "timeout")
"""A UGV's end; ``collision``: a collision whose kind the row does not tell."""


@dataclass(frozen=True, slots=True)
class VehicleEnd:
    """How one UGV's episode ended, as its final event told."""

    id: str
    outcome: str
    """``success``, ``collision``, ``timeout`` or ``running`` (no final event came)."""
    time: float
    """When it ended (s); nan while running."""
    hit: str = ""
    """``obstacle``, ``terrain`` or ``robot`` after a collision."""


def outcome_lines(outcome: str, ends: Sequence[VehicleEnd]) -> str:
    """The fleet's line (all reached, first collision, makespan, collisions by kind),
    then one line per UGV."""
    hits = [e.time for e in ends if e.outcome == "collision"]
    makespan = max((e.time for e in ends), default=math.nan) if outcome == "success" \
        else math.nan
    head = (f"outcome={outcome} reached={sum(e.outcome == 'success' for e in ends)}/"
            f"{len(ends)} makespan={_seconds(makespan)} first_collision="
            f"{_seconds(min(hits) if hits else math.nan)} "
            + " ".join(f"{k}_collisions={sum(e.hit == k for e in ends)}"
                       for k in ("robot", "obstacle", "terrain")))
    lines = [f"  {e.id}: outcome={e.outcome} time={_seconds(e.time)}"
             + (f" hit={e.hit}" if e.hit else "") for e in ends]
    return "\n".join([head, *lines])


def _seconds(value: float) -> str:
    return "none" if math.isnan(value) else f"{value:.1f}s"


def _ids(header: Sequence[str]) -> list[str]:
    return [c.removesuffix("_outcome") for c in header if c.endswith("_outcome")]


def _end(row: dict[str, str], vid: str) -> str:
    outcome = row[f"{vid}_outcome"]
    if outcome == "success":
        return "reached"
    if outcome != "collision":
        return "timeout"
    return _hit(row, vid)


def _hit(row: dict[str, str], vid: str) -> str:
    """What ``vid`` collided with: its ``<id>_hit`` column, or (a sweep without it) the
    only kind the trial counts; ``collision`` when the trial counts several kinds."""
    if row.get(f"{vid}_hit"):
        return row[f"{vid}_hit"]
    kinds = [k for k in ("robot", "obstacle", "terrain") if int(row[f"{k}_collisions"]) > 0]
    return kinds[0] if len(kinds) == 1 else "collision"


def vehicle_table(rows: Sequence[dict[str, str]], ids: Sequence[str]) -> list[dict[str, str]]:
    """Per UGV: outcome shares over the trials and mean time to goal (s)."""
    out = []
    for vid in ids:
        ends = [_end(r, vid) for r in rows]
        times = [float(r[f"{vid}_time"]) for r in rows if r[f"{vid}_outcome"] == "success"]
        line = {"ugv": vid, "trials": str(len(rows))}
        line.update({e: f"{ends.count(e) / len(rows):.4f}" for e in ENDS})
        line["mean_time_to_goal"] = f"{statistics.fmean(times):.4f}" if times else ""
        out.append(line)
    return out


def fleet_table(rows: Sequence[dict[str, str]]) -> dict[str, str]:
    """The fleet's figures over the trials."""
    n = len(rows)
    ok = sum(r["success"] == "1" for r in rows)
    lo, hi = wilson_interval(ok, n)
    spans = [float(r["makespan"]) for r in rows if r["makespan"]]
    return {"trials": str(n), "all_reached": f"{ok / n:.4f}", "all_reached_lo": f"{lo:.4f}",
            "all_reached_hi": f"{hi:.4f}",
            "robot_collision_trials": str(sum(int(r["robot_collisions"]) > 0 for r in rows)),
            "robots_in_robot_collisions": str(sum(int(r["robot_collisions"]) for r in rows)),
            "obstacle_collision_trials": str(sum(int(r["obstacle_collisions"]) > 0
                                                 for r in rows)),
            "timeout_trials": str(sum(r["outcome"] == "timeout" for r in rows)),
            "mean_makespan": f"{statistics.fmean(spans):.4f}" if spans else "",
            "mean_reached": f"{statistics.fmean(int(r['reached']) for r in rows):.4f}"}


def _write(path: Path, rows: Sequence[dict[str, str]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _figure(path: Path, table: Sequence[dict[str, str]], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    bottom = [0.0] * len(table)
    labels = [t["ugv"] for t in table]
    for end, colour in zip(ENDS, ("tab:green", "tab:red", "tab:brown", "tab:purple",
                                  "tab:pink", "tab:grey"), strict=True):
        share = [100 * float(t[end]) for t in table]
        ax.bar(labels, share, bottom=bottom, label=end, color=colour)
        bottom = [b + s for b, s in zip(bottom, share, strict=True)]
    ax.set_ylabel("trials (%)")
    ax.set_xlabel("UGV")
    ax.set_ylim(0, 100)
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) not in (1, 2):
        print("usage: python -m compose.run.fleet_report OUT [PREFIX]", file=sys.stderr)
        return 2
    out, prefix = Path(args[0]), args[1] if len(args) == 2 else "fleet"
    episodes = out / "episodes.csv"
    if not episodes.is_file():
        print(f"{episodes}: no such file (run `cosim sweep` of a fleet first)", file=sys.stderr)
        return 2
    with episodes.open(newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        ids = _ids(reader.fieldnames or [])
    if not rows or not ids or "success" not in rows[0]:
        print(f"{episodes}: not a fleet sweep (no success or <ugv>_outcome columns)",
              file=sys.stderr)
        return 2
    table = vehicle_table(rows, ids)
    _write(out / f"{prefix}-vehicles.csv", table)
    _write(out / f"{prefix}-outcomes.csv", [fleet_table(rows)])
    _figure(out / f"{prefix}.png", table, f"Each UGV's outcome over {len(rows)} trials")
    print(f"wrote {out / (prefix + '-vehicles.csv')}, {out / (prefix + '-outcomes.csv')}, "
          f"{out / (prefix + '.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
