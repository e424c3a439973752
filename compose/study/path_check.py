"""The global path on the true map against the shortest collision-free path, computed
another way (docs/results/global-path/).

``python -m compose.study.path_check OUT [--seed 4] [--layouts 300] [--coverage 0.1,0.2,0.3]``
writes ``OUT/path-check.csv``: for each random layout of ``terrain-random.toml`` (one per
seed and coverage, as a sweep draws them), the length of the global path the planner
follows (``ugv_planner.global_path``: a grid search, then line-of-sight shortcuts) and
of the shortest path over a visibility graph (networkx), both at the planner's
clearance ``ugv.radius + global_path.margin`` from every item, and their ratio;
``OUT/path-check-summary.csv`` per coverage (layouts, how many have no path either way,
the mean and largest ratio, the share within 10 %), ``OUT/path-check-over.csv`` the
layouts more than 10 % longer, and ``OUT/path-check.png`` the share of layouts
within each excess per coverage.

The visibility graph is independent of the planner's code: its nodes are the start, the
goal and the vertices of the items grown by the clearance (round parts as polygons drawn
round the grown circle, their sides touching it, so that they cover it and no gap opens
between two grown items that touch: the reference is, if anything, a little longer than
the true shortest path, by less than 1 / cos(π / (4 ``QUAD_SEGS``)) - 1 on its arcs),
its edges the straight lines between nodes that enter no grown item, and networkx's
Dijkstra gives the length.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from compose.cli.overrides import apply_overrides
from compose.run.shipped import load_named
from protocol.errors import ExitCode, NoGlobalPath
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap, item_geometry
from ugv_planner.global_path import global_waypoints
from world_sim import World

__all__ = ["layout_row", "main", "summary_rows", "visibility_length"]

Point = tuple[float, float]
QUAD_SEGS = 16
"""Sides per quarter circle of a grown disc in the visibility graph."""


def visibility_length(terrain: TerrainMap, start: Point, goal: Point,
                      clearance: float) -> float:
    """The shortest path (m) from ``start`` to ``goal`` keeping ``clearance`` from every
    item, over the visibility graph (module docstring); inf when there is none."""
    import networkx as nx

    out = 1.0 / math.cos(math.pi / (4 * QUAD_SEGS))  # a polygon round its circle
    grown = [core.buffer((radius + clearance) * out, quad_segs=QUAD_SEGS)
             for core, radius in map(item_geometry, terrain.items)]
    union = shapely.union_all(grown)
    xy, before, after = _corners(union, terrain.width, terrain.height)
    xy = np.concatenate((np.asarray([start, goal]), xy))
    before = np.concatenate((np.full((2, 2), np.nan), before))
    after = np.concatenate((np.full((2, 2), np.nan), after))
    # a hair inside, so that an edge along a boundary or through a vertex is not a crossing
    walls = shapely.STRtree(shapely.get_parts(union.buffer(-1e-6)))
    g = nx.Graph()
    g.add_nodes_from(range(len(xy)))
    for i in range(len(xy) - 1):
        j = np.arange(i + 1, len(xy))
        d = xy[j] - xy[i]
        j = j[_tangent(d, xy[i] - before[i], xy[i] - after[i])
              & _tangent(d, xy[j] - before[j], xy[j] - after[j])]
        lines = shapely.linestrings(np.stack((np.broadcast_to(xy[i], (j.size, 2)), xy[j]),
                                             axis=1))
        hit = np.zeros(j.size, dtype=bool)
        hit[walls.query(lines, predicate="intersects")[0]] = True
        g.add_weighted_edges_from((i, int(k), math.dist(xy[i], xy[k])) for k in j[~hit])
    try:
        return float(nx.shortest_path_length(g, 0, 1, weight="weight"))
    except nx.NetworkXNoPath:
        return math.inf


def _corners(union: Any, width: float, height: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The convex vertices of the grown items' outlines inside the map, with the vertex
    before and after each along its outline. A shortest path bends only at convex
    vertices, and only along a line that touches the outline there (``_tangent``)."""
    out: list[np.ndarray] = []
    for poly in shapely.get_parts(shapely.orient_polygons(union)):  # exteriors CCW
        ring = np.asarray(poly.exterior.coords)[:-1]
        prev, nxt = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
        u, v = ring - prev, nxt - ring
        convex = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0] > 0.0
        inside = ((ring[:, 0] >= 0.0) & (ring[:, 0] <= width)
                  & (ring[:, 1] >= 0.0) & (ring[:, 1] <= height))
        keep = convex & inside
        out.append(np.stack((ring[keep], prev[keep], nxt[keep])))
    if not out:
        return np.empty((0, 2)), np.empty((0, 2)), np.empty((0, 2))
    every = np.concatenate(out, axis=1)
    return every[0], every[1], every[2]


def _tangent(d: np.ndarray, to_before: np.ndarray, to_after: np.ndarray) -> np.ndarray:
    """Whether lines of directions ``d`` leave both outline neighbours on one side (NaN
    neighbours, the start and the goal: always)."""
    a = d[:, 0] * to_before[..., 1] - d[:, 1] * to_before[..., 0]
    b = d[:, 0] * to_after[..., 1] - d[:, 1] * to_after[..., 0]
    return np.asarray(~(a * b < 0.0))


def _length(start: Point, waypoints: Sequence[Point]) -> float:
    points = (start, *waypoints)
    return sum(math.dist(a, b) for a, b in zip(points, points[1:], strict=False))


def layout_row(scenario: Scenario) -> dict[str, Any]:
    """One layout's row of ``path-check.csv`` (module docstring)."""
    terrain = World(scenario).terrain_map
    start, goal = scenario.ugv.start, scenario.waypoints[-1]
    clearance = scenario.ugv.radius + scenario.global_path.margin
    try:
        path = global_waypoints(terrain, start, goal, clearance,
                                scenario.global_path.resolution)
        planned = _length(start, path)
    except NoGlobalPath:
        path, planned = (), math.inf
    shortest = visibility_length(terrain, start, goal, clearance)
    ratio = planned / shortest if math.isfinite(shortest) and shortest > 0 else math.nan
    return {"coverage": scenario.terrain.random.coverage, "seed": scenario.seed,
            "items": len(terrain.items), "global_length": round(planned, 4),
            "shortest_length": round(shortest, 4), "ratio": round(ratio, 5),
            "waypoints": len(path)}


def summary_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """``path-check-summary.csv``'s rows: one per coverage (module docstring)."""
    out = []
    for c in sorted({float(r["coverage"]) for r in rows}):
        cell = [r for r in rows if float(r["coverage"]) == c]
        ratios = [float(r["ratio"]) for r in cell if math.isfinite(float(r["ratio"]))]
        out.append({"coverage": c, "layouts": len(cell),
                    "no_path": len(cell) - len(ratios),
                    "mean_ratio": round(sum(ratios) / len(ratios), 5) if ratios else math.nan,
                    "max_ratio": round(max(ratios), 5) if ratios else math.nan,
                    "within_10pct": round(sum(x <= 1.1 for x in ratios) / len(ratios), 5)
                    if ratios else math.nan})
    return out


def _write(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _plot(rows: list[dict[str, Any]], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    coverages = sorted({r["coverage"] for r in rows})
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for c in coverages:  # the share of layouts at most x % longer: every layout is drawn
        excess = np.sort([(r["ratio"] - 1.0) * 100 for r in rows if r["coverage"] == c
                          and math.isfinite(r["ratio"])])
        ax.step(excess, np.arange(1, excess.size + 1) / excess.size, where="post",
                label=f"{c:.0%} coverage")
    ax.axvline(10.0, color="tab:red", linestyle="--", label="10 % longer")
    ax.set_xlabel("global path longer than the shortest (%)")
    ax.set_ylabel("share of layouts")
    ax.set_ylim(0.0, 1.02)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m compose.study.path_check",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path, help="folder for path-check.csv and path-check.png")
    p.add_argument("--seed", type=int, default=4, help="the first layout's seed (default: 4, as "
                   "the terrain grid's sweeps)")
    p.add_argument("--layouts", type=int, default=300, help="layouts per coverage (seeds "
                   "SEED, SEED + 1, ...; default: 300)")
    p.add_argument("--coverage", default="0.1,0.2,0.3",
                   help="terrain.random.coverage values, comma-separated")
    args = p.parse_args(argv)
    try:
        import networkx  # noqa: F401
    except ImportError:
        print("path_check: needs networkx (pip install '.[study]')", file=sys.stderr)
        return int(ExitCode.BAD_INPUT)
    base = load_named("terrain-random")
    rows = []
    coverages = [float(c) for c in args.coverage.split(",")]
    for c in coverages:
        for seed in range(args.seed, args.seed + args.layouts):
            rows.append(layout_row(apply_overrides(
                base, [f"terrain.random.coverage={c}"], seed)))
        print(f"coverage {c:g}: {len(rows)} layouts", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    _write(args.out / "path-check.csv", rows)
    _write(args.out / "path-check-summary.csv", summary_rows(rows))
    over = [r for r in rows if float(r["ratio"]) > 1.1] or [dict.fromkeys(rows[0], "")]
    _write(args.out / "path-check-over.csv", over)
    _plot(rows, args.out / "path-check.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
