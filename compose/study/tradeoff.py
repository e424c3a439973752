"""Collision risk against travel efficiency: one setting varied, averaged over the rest.

The paper chooses its settings by "balancing collision risk and travel efficiency"
(Sec. II-A, on d_sz). This reads sweep summaries (``summary.csv``), averages each
(series, value) pair over every other swept key (e.g. the obstacle counts, each cell
weighing the same) and draws success ratio and time to goal against the varied value,
and success against time: the trade-off a default is chosen on.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from protocol.errors import ScenarioError

__all__ = ["TradeoffPoint", "format_tradeoff", "plot_tradeoff", "read_summary", "tradeoff"]


@dataclass(frozen=True, slots=True)
class TradeoffPoint:
    """One (series, value) pair averaged over the other swept keys."""

    series: str
    value: str
    success: float
    """Mean success ratio over the cells (each cell weighs the same)."""
    time: float
    """Mean time to goal of the successful episodes (s), averaged over the cells."""
    cells: int
    episodes: int


def read_summary(path: Path) -> list[dict[str, str]]:
    """The rows of a sweep's ``summary.csv``."""
    try:
        with path.open(newline="") as f:
            return list(csv.DictReader(f))
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such summary file (cosim sweep writes "
                            "OUT/summary.csv)") from None


def _sort_key(text: str) -> tuple[int, float, str]:
    try:
        return (0, float(text), text)
    except ValueError:
        return (1, 0.0, text)


def tradeoff(rows: Sequence[dict[str, str]], vary: str,
             series: str | None = None) -> list[TradeoffPoint]:
    """Average the summary ``rows`` per (``series``, ``vary``) value."""
    for key in (vary, series):
        if key is not None and rows and key not in rows[0]:
            raise ScenarioError(f"{key}: not a swept key of this summary "
                                f"(columns: {', '.join(rows[0])})")
    groups: dict[tuple[str, str], list[dict[str, str]]] = defaultdict(list)
    for row in rows:
        groups[(row[series] if series else "", row[vary])].append(row)
    points = []
    for (name, value), cells in groups.items():
        times = [float(c["mean_time_success"]) for c in cells if c["mean_time_success"]]
        points.append(TradeoffPoint(
            name, value, sum(float(c["success"]) for c in cells) / len(cells),
            sum(times) / len(times) if times else math.nan, len(cells),
            sum(int(c["n"]) for c in cells)))
    return sorted(points, key=lambda p: (_sort_key(p.series), _sort_key(p.value)))


def format_tradeoff(labelled: Sequence[tuple[str, list[TradeoffPoint]]], vary: str,
                    series: str | None) -> str:
    """A Markdown table: success (%) and time to goal (s) per value, one column pair per set."""
    head = [*([series] if series else []), vary]
    for label, _ in labelled:
        head += [f"success {label} (%)", f"time {label} (s)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    keys = sorted({(p.series, p.value) for _, pts in labelled for p in pts},
                  key=lambda k: (_sort_key(k[0]), _sort_key(k[1])))
    for key in keys:
        row = [*([key[0]] if series else []), key[1]]
        for _, pts in labelled:
            found = [p for p in pts if (p.series, p.value) == key]
            row += ([f"{100 * found[0].success:.1f}", f"{found[0].time:.2f}"] if found
                    else ["", ""])
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def plot_tradeoff(path: Path, labelled: Sequence[tuple[str, list[TradeoffPoint]]],
                  vary: str, series: str | None, title: str = "") -> Path:
    """Three panels: success vs value, time vs value, success vs time (labelled by value)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4))
    styles = ("-", "--", ":", "-.")
    for i, (label, points) in enumerate(labelled):
        names = sorted({p.series for p in points}, key=_sort_key)
        for j, name in enumerate(names):
            pts = [p for p in points if p.series == name]
            xs = [float(p.value) for p in pts]
            legend = ", ".join(part for part in (label, f"{series}={name}" if series else "")
                               if part)
            colour = f"C{j}"
            axes[0].plot(xs, [p.success for p in pts], styles[i % 4], marker="o",
                         color=colour, label=legend)
            axes[1].plot(xs, [p.time for p in pts], styles[i % 4], marker="o", color=colour)
            axes[2].plot([p.time for p in pts], [p.success for p in pts], styles[i % 4],
                         marker="o", color=colour)
            for p in pts:
                axes[2].annotate(p.value, (p.time, p.success), fontsize=7,
                                 textcoords="offset points", xytext=(3, 3))
    axes[0].set(xlabel=vary, ylabel="success ratio (mean over cells)")
    axes[1].set(xlabel=vary, ylabel="time to goal of successes (s)")
    axes[2].set(xlabel="time to goal of successes (s)", ylabel="success ratio",
                title=f"labels: {vary}")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
