"""Planners side by side from one sweep with ``planner.name`` as an axis.

Per cell (every swept key but the planner) and planner: success with its Wilson 95 %
interval, success among the episodes the oracle found solvable (when the oracle is in the
grid: same seeds, so the same worlds), time to goal against ``straight`` on the seeds both
finish, path length, minimum separation, the median planner time per frame (from
``timing.csv``) and, on terrain, the episodes that ended against static terrain
(``terrain_collisions``, a count, apart from the collisions with moving obstacles).
Writes ``compare.csv`` and ``compare.png`` (one panel per perception).

    cosim compare results/planners     # again, from a finished sweep
    cosim compare results/all --from results/paper results/sampling
"""

from __future__ import annotations

import csv
import shutil
import statistics
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from compose.study.stats import wilson_interval  # noqa: E402
from compose.study.sweep_merge import merge_sweeps, read_rows, swept_keys  # noqa: E402
from protocol.errors import ScenarioError  # noqa: E402

__all__ = ["compare", "compare_figure", "compare_sweep", "format_compare", "main",
           "plot_compare", "rebuild"]

PLANNER = "planner.name"
PERCEPTION = "sensor.perception"
ORACLE_IGNORES = (PERCEPTION, "global_path.map")
"""Keys that do not change what the oracle solves: it searches with the world itself."""


def compare(rows: Sequence[dict[str, str]], timing: Sequence[dict[str, str]],
            keys: Sequence[str]) -> list[dict[str, str]]:
    """One row per (cell, planner) in sweep order; see the module docstring."""
    cell_keys = [k for k in keys if k != PLANNER]
    groups: dict[tuple[str, ...], list[dict[str, str]]] = defaultdict(list)
    for row in rows:
        groups[(*(row[k] for k in cell_keys), row[PLANNER])].append(row)
    plan_us: dict[tuple[str, ...], list[float]] = defaultdict(list)
    for row in timing:
        plan_us[(*(row[k] for k in cell_keys), row[PLANNER])].append(float(row["planner_time_us"]))
    out = []
    for group, members in groups.items():
        cell = group[:-1]
        solvable = _solvable_seeds(groups, cell, cell_keys)
        straight = {r["seed"]: float(r["time"]) for r in groups.get((*cell, "straight"), [])
                    if r["outcome"] == "success"}
        out.append(_line(dict(zip([*cell_keys, PLANNER], group, strict=True)), members,
                         solvable, straight, plan_us.get(group, [])))
    return out


def _solvable_seeds(groups: dict[tuple[str, ...], list[dict[str, str]]],
                    cell: tuple[str, ...], cell_keys: Sequence[str]) -> set[str] | None:
    """The seeds the oracle solved in ``cell``'s worlds: its own cell, else the one that
    matches on every key it does not leave blank (sweep.applicable) or ignore
    (``ORACLE_IGNORES``)."""
    oracle = groups.get((*cell, "oracle"))
    if oracle is None:
        oracle = next((m for g, m in groups.items() if g[-1] == "oracle" and all(
            v in ("", c) or k in ORACLE_IGNORES
            for v, c, k in zip(g[:-1], cell, cell_keys, strict=True))), None)
    if oracle is None:
        return None
    return {r["seed"] for r in oracle if r.get("solvable") == "1"}


def _line(head: dict[str, str], members: list[dict[str, str]], solvable: set[str] | None,
          straight: dict[str, float], plan_us: list[float]) -> dict[str, str]:
    n = len(members)
    wins = [r for r in members if r["outcome"] == "success"]
    lo, hi = wilson_interval(len(wins), n)
    line = {**head, "n": str(n), "success": f"{len(wins) / n:.4f}", "success_lo": f"{lo:.4f}",
            "success_hi": f"{hi:.4f}"}
    if solvable is not None:
        mine = [r for r in members if r["seed"] in solvable]
        line["solvable"] = f"{len(mine) / n:.4f}"
        line["success_of_solvable"] = _ratio(sum(r["outcome"] == "success" for r in mine),
                                             len(mine))
    both = [r for r in wins if r["seed"] in straight]
    line["time_vs_straight"] = _ratio(sum(float(r["time"]) for r in both),
                                      sum(straight[r["seed"]] for r in both))
    line["mean_time_success"] = _mean([float(r["time"]) for r in wins])
    line["mean_path_length_success"] = _mean([float(r["path_length"]) for r in wins])
    line["mean_min_separation"] = _mean([float(r["min_separation"]) for r in members])
    line["median_planner_time_us"] = f"{statistics.median(plan_us):.1f}" if plan_us else ""
    if "terrain_collision" in members[0]:
        line["terrain_collisions"] = str(sum(r["terrain_collision"] == "1" for r in members))
    return line


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.4f}" if b else ""


def _mean(xs: list[float]) -> str:
    return f"{sum(xs) / len(xs):.4f}" if xs else ""


def format_compare(lines: list[dict[str, str]], keys: Sequence[str]) -> str:
    """A Markdown table of :func:`compare`'s lines."""
    cols = [k for k in keys if k != PLANNER]
    head = [*cols, "planner", "success [95 % CI]", "of solvable", "time / straight",
            "path (m)", "min sep (m)", "plan (µs, median episode mean)"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in lines:
        ok = f"{100 * float(s['success']):.1f} [{100 * float(s['success_lo']):.1f}, " \
             f"{100 * float(s['success_hi']):.1f}]"
        solv = s.get("success_of_solvable", "")
        cells = [*(s[k] for k in cols), s[PLANNER], ok,
                 f"{100 * float(solv):.1f}" if solv else "",
                 s["time_vs_straight"], s["mean_path_length_success"],
                 s["mean_min_separation"], s["median_planner_time_us"]]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


DASHES = ("-", "--", ":", "-.")
"""Line styles of a planner's lines for successive values of the other swept keys."""


def plot_compare(path: Path, lines: list[dict[str, str]], x_key: str, title: str,
                 series: Sequence[str] = ()) -> None:
    """Write :func:`compare_figure` to ``path``."""
    fig = compare_figure(lines, x_key, title, series)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def compare_figure(lines: list[dict[str, str]], x_key: str, title: str,
                   series: Sequence[str] = ()) -> Figure:
    """Success (%, as Fig. 5) against ``x_key``, one line per planner and value of the
    other swept keys ``series`` (one colour per planner, one dash per value), one panel
    per perception; ``title`` once, above the panels."""
    perceptions = sorted({s.get(PERCEPTION, "") for s in lines})
    fig, axes = plt.subplots(1, len(perceptions), figsize=(6 * len(perceptions), 4.5),
                             squeeze=False, sharey=True)
    # one colour per planner in every panel; the oracle's open squares let a planner at
    # 100 % show through them
    names = [n for n in dict.fromkeys(s[PLANNER] for s in lines) if n != "oracle"]
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {n: cycle[i % len(cycle)] for i, n in enumerate(names)}
    dashes: dict[tuple[str, ...], int] = {}
    for ax, perception in zip(axes[0], perceptions, strict=True):
        mine = [s for s in lines if s.get(PERCEPTION, "") == perception]
        for name, *rest in dict.fromkeys((s[PLANNER], *(_value(s[k]) for k in series))
                                         for s in mine):
            # (x, success, low, high), the ratios in %
            pts = sorted((float(s[x_key]), 100 * float(s["success"]),
                          100 * float(s["success_lo"]), 100 * float(s["success_hi"]))
                         for s in mine
                         if s[PLANNER] == name and [_value(s[k]) for k in series] == rest)
            xs, ys = [p[0] for p in pts], [p[1] for p in pts]
            err = [[p[1] - p[2] for p in pts], [p[3] - p[1] for p in pts]]
            label = ", ".join([name, *(f"{k}={v}" for k, v in zip(series, rest, strict=True))])
            style: dict[str, object] = (
                {"color": "k", "linestyle": "--", "marker": "s", "markerfacecolor": "none",
                 "zorder": 1} if name == "oracle" else
                {"color": colour[name], "marker": "o", "zorder": 2,
                 "linestyle": DASHES[dashes.setdefault(tuple(rest), len(dashes)) % 4]})
            ax.errorbar(xs, ys, yerr=err, capsize=3, label=label, **style)
        if perception:
            ax.set_title(f"perception: {perception}")
        ax.set_xlabel(x_key)
        ax.set_ylim(0, 105)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    axes[0][0].set_ylabel("success (%, 95 % CI)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _value(text: str) -> str:
    """A swept value as one spelling: 0 and 0.0 (a merged sweep may have both) are one."""
    try:
        return f"{float(text):g}"
    except ValueError:
        return text


def compare_sweep(out: Path, keys: Sequence[str], title: str) -> str:
    """Read ``out``'s episodes and timing, write compare.csv and compare.png; the table."""
    lines = compare(read_rows(out / "episodes.csv"), read_rows(out / "timing.csv"), keys)
    with (out / "compare.csv").open("w", newline="") as f:
        fields = list(dict.fromkeys(k for s in lines for k in s))
        writer = csv.DictWriter(f, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(lines)
    x_key = next((k for k in keys if k not in (PLANNER, PERCEPTION)), None)
    if x_key is not None:
        series = [k for k in keys if k not in (PLANNER, PERCEPTION, x_key)]
        plot_compare(out / "compare.png", lines, x_key, title, series)
    return format_compare(lines, keys)


def rebuild(sweep: Path, sources: Sequence[Path] = ()) -> str:
    """compare.csv and compare.png of the finished sweep in ``sweep`` (with ``sources``,
    first merged into that new folder); the table. Raises ScenarioError (one line)."""
    if sources:
        try:
            sweep.mkdir(parents=True, exist_ok=False)
        except OSError as exc:
            raise ScenarioError(f"{sweep}: {exc.strerror or exc} (the merge writes a new "
                                "folder)") from None
        try:
            merge_sweeps(list(sources), sweep)
        except ScenarioError:
            shutil.rmtree(sweep)
            raise
    episodes = sweep / "episodes.csv"
    keys = swept_keys(episodes)
    if PLANNER not in keys:
        raise ScenarioError(f"{episodes}: {PLANNER} was not swept (sweep it, e.g. "
                            f"--set {PLANNER}=paper,sampling)")
    return compare_sweep(sweep, keys, sweep.name)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m compose.study.compare``: ``cosim compare`` (compose.cli.compare)."""
    from compose.cli.main import main as cosim

    return cosim(["compare", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
