"""The sweep figure: success (%) against the swept axis, one line per other setting.

The x axis is the swept numeric axis with the most values (``obstacles.count`` for Fig. 5,
``sensor.latency`` for a latency sweep) unless the caller names one. Every other swept
combination is a line with its 95 % Wilson interval as a band; axes swept over one value
go in the subtitle. Lines whose results are identical (the ``straight`` baseline ignores
r_ca) are drawn once, their label listing every value they stand for, so no setting is
hidden behind an "any".
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

__all__ = ["LABELS", "figure_name", "label_of", "plot_sweep", "x_axis"]

LABELS = {
    "obstacles.count": ("obstacles", "number of obstacles"),
    "planner.params.critical_radius": ("r_ca", "critical radius r_ca (m)"),
    "planner.params.safe_zone_distance": ("d_sz", "safe-zone distance d_sz (m)"),
    "planner.speed": ("speed", "robot speed (m/s)"),
    "planner.name": ("planner", "planner"),
    "sensor.latency": ("latency", "track latency (s)"),
    "sensor.rate": ("rate", "sensor rate (Hz)"),
    "sensor.detection_probability": ("p_d", "detection probability"),
    "sensor.position_noise": ("sigma", "position noise sigma (m)"),
    "sensor.perception": ("perception", "perception"),
    "obstacles.max_speed": ("V", "obstacle max speed V (m/s)"),
    "planner.params.latency_compensation": ("latency compensation", "latency compensation"),
    "planner.params.case_2_side": ("case-2 side", "case-2 side"),
}
"""Short legend name and axis label per swept key; others use their last part."""
UNITS = {"planner.params.critical_radius": " m", "planner.params.safe_zone_distance": " m",
         "sensor.latency": " s", "sensor.rate": " Hz", "sensor.position_noise": " m",
         "planner.speed": " m/s", "obstacles.max_speed": " m/s"}
PAPER_BANDS = ((1, 4, 85, 100, "paper: >85 % (1-4)"), (5, 7, 70, 90, "paper: 70-90 % (5-7)"))
"""What the paper states for Fig. 5 (docs/paper.md, Results); it gives no per-cell numbers."""

Point = tuple[float, float, float, float]
"""x, success, low and high end of its interval (%)."""


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def label_of(key: str) -> tuple[str, str]:
    """(short legend name, axis label) of a swept key."""
    if key in LABELS:
        return LABELS[key]
    last = key.split(".")[-1]
    return last, last.replace("_", " ")


def x_axis(summary: Sequence[dict[str, str]], keys: Sequence[str]) -> str:
    """The swept numeric axis with the most values (ties: the first); else the first."""
    def values(k: str) -> int:
        return len({s[k] for s in summary})
    numeric = [k for k in keys if all(_is_number(s[k]) for s in summary)]
    ranked = sorted(numeric or list(keys), key=lambda k: -values(k))
    return ranked[0]


def figure_name(x_key: str) -> str:
    """``fig5.png`` for an obstacle sweep (the paper's figure), else after the x axis."""
    return "fig5.png" if x_key == "obstacles.count" else f"success-vs-{x_key.replace('.', '-')}.png"


def _value(key: str, value: str) -> str:
    return f"{value}{UNITS.get(key, '')}"


def _lines(summary: Sequence[dict[str, str]], x_key: str, others: Sequence[str],
           categories: list[str]) -> list[tuple[str, list[Point]]]:
    raw: dict[tuple[str, ...], list[Point]] = defaultdict(list)
    for s in summary:
        x = categories.index(s[x_key]) if categories else float(s[x_key])
        raw[tuple(s[k] for k in others)].append(
            (float(x), 100 * float(s["success"]), 100 * float(s["success_lo"]),
             100 * float(s["success_hi"])))
    groups: dict[tuple[Point, ...], list[tuple[str, ...]]] = {}
    for combo, pts in raw.items():
        groups.setdefault(tuple(sorted(pts)), []).append(combo)
    out = []
    for series, combos in groups.items():
        parts = []
        for i, key in enumerate(others):
            vals = sorted({c[i] for c in combos}, key=lambda v: (not _is_number(v),
                                                                  float(v) if _is_number(v) else v))
            text = "/".join(vals)
            parts.append(f"{label_of(key)[0]} {_value(key, text)}"
                         + (" (identical)" if len(vals) > 1 else ""))
        out.append((", ".join(parts), list(series)))
    return sorted(out, key=lambda item: ("straight" in item[0], item[0]))


def _paper_bands(ax: Axes) -> None:
    for lo, hi, ylo, yhi, label in PAPER_BANDS:
        ax.fill_between([lo - 0.3, hi + 0.3], ylo, yhi, color="0.88", alpha=0.7, lw=0)
        ax.text(lo - 0.25, ylo + 1, label, fontsize=7, color="0.35")


def plot_sweep(path: Path, summary: Sequence[dict[str, str]], keys: Sequence[str],
               title: str = "", x_key: str | None = None) -> Path:
    """Draw the sweep figure to ``path`` (PNG) and return it."""
    x_key = x_key or x_axis(summary, keys)
    swept = [k for k in keys if k != x_key and len({s[k] for s in summary}) > 1]
    fixed = [k for k in keys if k != x_key and k not in swept]
    numeric = all(_is_number(s[x_key]) for s in summary)
    categories = [] if numeric else sorted({s[x_key] for s in summary})
    fig, ax = plt.subplots(figsize=(8, 5))
    if categories:
        ax.set_xticks(range(len(categories)), categories)
    if x_key == "obstacles.count":
        _paper_bands(ax)
    for label, pts in _lines(summary, x_key, swept, categories):
        xs, ys, los, his = zip(*pts, strict=True)
        dashed = "straight" in label
        line = ax.plot(xs, ys, marker="o", ms=4, ls="--" if dashed else "-",
                       color="0.3" if dashed else None, label=label or "success")[0]
        ax.fill_between(xs, los, his, color=line.get_color(), alpha=0.15, lw=0)
    ax.set_xlabel(label_of(x_key)[1])
    ax.set_ylabel("success (%), 95 % interval shaded")
    ax.set_ylim(0, 101)
    ax.grid(alpha=0.3)
    note = ", ".join(f"{label_of(k)[0]} {_value(k, summary[0][k])}" for k in fixed)
    ax.set_title(title + (f"\n{note}" if note else ""), fontsize=10)
    if swept or len(ax.get_lines()) > 1:
        ax.legend(fontsize=8, ncol=2, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
