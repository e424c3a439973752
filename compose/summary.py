"""Per-cell summary of a sweep (ratios with 95 % intervals) and the Fig. 5 picture."""

from __future__ import annotations

import csv
from collections import Counter, defaultdict
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from compose.stats import wilson_interval  # noqa: E402
from compose.sweep import TRACKING_COLUMNS  # noqa: E402

__all__ = ["SUMMARY_COLUMNS", "format_table", "plot_fig5", "summarise", "write_summary"]

OUTCOMES = ("success", "collision", "timeout")
SUMMARY_COLUMNS = ["n", *(f"{o}{s}" for o in OUTCOMES for s in ("", "_lo", "_hi")),
                   "mean_time_success", "mean_path_length_success", "mean_min_separation"]
PAPER_BANDS = ((1, 4, 0.85, 1.0, "paper: >85 % (1-4)"), (5, 7, 0.70, 0.90, "paper: 70-90 % (5-7)"))
"""What the paper states for Fig. 5 (docs/paper.md, Results); it gives no per-cell numbers."""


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


Series = list[tuple[float, float, float, float]]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _merge_identical(lines: dict[tuple[str, ...], Series], keys: Sequence[str]
                     ) -> list[tuple[str, Series]]:
    """One line per distinct series; a key that varies inside a merged group reads "any".

    The ``straight`` baseline ignores r_ca, so its five lines are one line.
    """
    groups: dict[tuple[tuple[float, float, float, float], ...], list[tuple[str, ...]]] = {}
    for combo, pts in sorted(lines.items()):
        groups.setdefault(tuple(sorted(pts)), []).append(combo)
    out = []
    for series, combos in groups.items():
        parts = []
        for i, key in enumerate(keys):
            values = {c[i] for c in combos}
            parts.append(f"{key.split('.')[-1]}={values.pop() if len(values) == 1 else 'any'}")
        out.append((", ".join(parts), list(series)))
    return sorted(out, key=lambda item: ("straight" in item[0], item[0]))


def plot_fig5(path: Path, summary: list[dict[str, str]], keys: Sequence[str],
              title: str = "Success ratio vs number of obstacles") -> Path:
    """Success ratio against ``obstacles.count``, one line per other swept combination."""
    numeric = [k for k in keys if all(_is_number(s[k]) for s in summary)]
    x_key = "obstacles.count" if "obstacles.count" in keys else (numeric or list(keys))[0]
    others = [k for k in keys if k != x_key]
    categories = sorted({s[x_key] for s in summary}) if x_key not in numeric else []
    lines: dict[tuple[str, ...], list[tuple[float, float, float, float]]] = defaultdict(list)
    for s in summary:
        x = categories.index(s[x_key]) if categories else float(s[x_key])
        lines[tuple(s[k] for k in others)].append(
            (x, float(s["success"]), float(s["success_lo"]), float(s["success_hi"])))
    fig, ax = plt.subplots(figsize=(8, 5))
    if categories:
        ax.set_xticks(range(len(categories)), categories)
    if x_key == "obstacles.count":
        for lo, hi, ylo, yhi, label in PAPER_BANDS:
            ax.fill_between([lo - 0.3, hi + 0.3], ylo, yhi, color="0.85", alpha=0.6, lw=0)
            ax.text(lo - 0.25, ylo + 0.01, label, fontsize=7, color="0.35")
    for label, pts in _merge_identical(lines, others):
        xs, ys, los, his = zip(*pts, strict=True)
        dashed = "straight" in label
        ax.errorbar(xs, ys, yerr=[[y - lo for y, lo in zip(ys, los, strict=True)],
                                  [hi - y for y, hi in zip(ys, his, strict=True)]],
                    marker="o", ms=4, capsize=2, ls="--" if dashed else "-",
                    color="0.3" if dashed else None, label=label or None)
    ax.set_xlabel(x_key.replace("obstacles.count", "number of obstacles"))
    ax.set_ylabel("success ratio")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    if others:
        ax.legend(fontsize=8, ncol=2, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
