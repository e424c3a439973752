"""Per-cell summary of a sweep (ratios with 95 % intervals) and its figure."""

from __future__ import annotations

import csv
from collections import Counter, defaultdict
from collections.abc import Sequence
from pathlib import Path

from compose.study.stats import wilson_interval
from compose.study.sweep import TRACKING_COLUMNS

__all__ = ["SUMMARY_COLUMNS", "format_table", "plot_fig5", "summarise", "write_summary"]

OUTCOMES = ("success", "collision", "timeout")
SUMMARY_COLUMNS = ["n", *(f"{o}{s}" for o in OUTCOMES for s in ("", "_lo", "_hi")),
                   "mean_time_success", "mean_path_length_success", "mean_min_separation"]


def summarise(rows: Sequence[dict[str, str]], keys: Sequence[str]) -> list[dict[str, str]]:
    """One row per cell: counts, ratios and Wilson 95 % intervals, means of successes."""
    cells: dict[tuple[str, ...], list[dict[str, str]]] = defaultdict(list)
    for row in rows:
        cells[tuple(row[k] for k in keys)].append(row)
    out = []
    for cell, members in cells.items():
        n = len(members)
        counts = Counter(r["outcome"] for r in members)
        summary = dict(zip(keys, cell, strict=True))
        summary["n"] = str(n)
        for o in OUTCOMES:
            lo, hi = wilson_interval(counts[o], n)
            summary.update({o: f"{counts[o] / n:.4f}", f"{o}_lo": f"{lo:.4f}",
                            f"{o}_hi": f"{hi:.4f}"})
        wins = [r for r in members if r["outcome"] == "success"]
        summary["mean_time_success"] = _mean(r["time"] for r in wins)
        summary["mean_path_length_success"] = _mean(r["path_length"] for r in wins)
        summary["mean_min_separation"] = _mean(r["min_separation"] for r in members)
        if "solvable" in members[0]:  # the oracle's share of solvable episodes
            summary["solvable"] = _mean(r["solvable"] for r in members if r["solvable"])
        for metric in TRACKING_COLUMNS:
            if metric in members[0]:
                summary[f"mean_{metric}"] = _mean(r[metric] for r in members
                                                  if r.get(metric, "") not in ("", "nan"))
        out.append(summary)
    return out


def _mean(values: object) -> str:
    xs = [float(v) for v in values]  # type: ignore[attr-defined]
    return f"{sum(xs) / len(xs):.4f}" if xs else ""


def write_summary(path: Path, summary: list[dict[str, str]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)


def format_table(summary: list[dict[str, str]], keys: Sequence[str]) -> str:
    """A Markdown table: one line per cell, success / collision / timeout with intervals."""
    head = [*keys, "n", "success [95 % CI]", "collision", "timeout"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summary:
        lo, hi = float(s["success_lo"]), float(s["success_hi"])
        ok = f"{float(s['success']):.3f} [{lo:.3f}, {hi:.3f}]"
        lines.append("| " + " | ".join([*(s[k] for k in keys), s["n"], ok,
                                        f"{float(s['collision']):.3f}",
                                        f"{float(s['timeout']):.3f}"]) + " |")
    return "\n".join(lines)


def plot_fig5(path: Path, summary: list[dict[str, str]], keys: Sequence[str],
              title: str = "Success ratio vs number of obstacles",
              x_key: str | None = None) -> Path:
    """Success (%) against the swept axis (compose.study.sweep_figure); matplotlib loads here."""
    from compose.study.sweep_figure import plot_sweep

    return plot_sweep(path, summary, keys, title=title, x_key=x_key)
