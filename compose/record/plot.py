"""Episode pictures in the style of the paper's Fig. 6, with time in them.

Obstacles (small dots) and the UGV (large dots) once per frame, coloured by simulation time
(one colour bar), so a dot's colour says when the body was there; at the moment of closest
approach every obstacle is outlined where it was, the UGV drawn there and the gap named.
The UAV's path and its sensor footprint (at closest approach), stars for waypoints, a red
cross for a collision; static terrain filled grey and the global path's waypoints as
diamonds (compose.record.terrain_layer); optionally the tracks the planner saw, with
2-sigma covariance ellipses, and its intermediate targets. compose.record.animate renders
the same episode frame by frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import PathCollection  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle, Ellipse, Polygon, Rectangle  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402
from matplotlib.transforms import Bbox  # noqa: E402

from compose.record.terrain_layer import chosen_radius, draw_static  # noqa: E402
from protocol.maps import OccupancyMap  # noqa: E402
from protocol.messages import EventKind, PlanState, TrackList, WorldEvent, WorldTruth  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402
from uav_observer import footprint_of  # noqa: E402

__all__ = ["Episode", "closest_approach", "episode_figure", "plot_episode", "plot_recorded"]

CMAP = "viridis"
"""Time colours: dark early, yellow late."""
UAV = "tab:brown"


class Episode(Protocol):
    """What a recorded episode offers for drawing (``Recording``, ``Collector``)."""

    @property
    def truths(self) -> Sequence[WorldTruth]: ...
    @property
    def events(self) -> Sequence[WorldEvent]: ...
    @property
    def plans(self) -> Sequence[PlanState]: ...
    @property
    def tracks(self) -> Sequence[TrackList]: ...


def plot_episode(path: str | Path, scenario: Scenario, truths: Sequence[WorldTruth],
                 events: Sequence[WorldEvent] = (), plans: Sequence[PlanState] = (),
                 tracks: Sequence[TrackList] = (), title: str = "",
                 maps: Sequence[OccupancyMap] = ()) -> Path:
    """Draw one episode to ``path`` (PNG) and return the path."""
    fig = episode_figure(scenario, truths, events, plans, tracks, title, maps=maps)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def episode_figure(scenario: Scenario, truths: Sequence[WorldTruth],
                   events: Sequence[WorldEvent] = (), plans: Sequence[PlanState] = (),
                   tracks: Sequence[TrackList] = (), title: str = "", *,
                   legend: bool = True, maps: Sequence[OccupancyMap] = ()) -> Figure:
    """The episode picture as a figure (the caller saves or renders and closes it);
    ``maps``: the drone's maps (``uav/map``), the last one drawn over the terrain."""
    # A long thin map (a corridor) still gets room for its title and colour bar.
    aspect = max(scenario.map.height / scenario.map.width, 0.3)
    fig, ax = plt.subplots(figsize=(7, 7 * aspect + (1.2 if legend else 0.6)))
    _draw_map(ax, scenario, maps)
    end_t = truths[-1].t if truths else 1.0
    norm = Normalize(0.0, max(end_t, 1e-9))
    _draw_obstacles(ax, truths, norm)
    _draw_uav(ax, truths, scenario)
    if tracks:
        _draw_tracks(ax, tracks)
    ugv = _draw_ugv(ax, truths, scenario, norm)
    _draw_closest_approach(ax, truths, scenario, norm)
    _draw_plans(ax, plans)
    _draw_events(ax, events, truths, scenario)
    if ugv is not None:
        fig.colorbar(ugv, ax=ax, fraction=0.04, pad=0.02, label="time (s)")
    radius = chosen_radius(plans)
    ax.set_title((title or scenario.name) + (f"\n{radius}" if radius else ""))
    if legend:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=7,
                  frameon=False)
    fig.tight_layout()
    return fig


def plot_recorded(path: str | Path, scenario: Scenario, episode: Episode, title: str,
                  tracks: bool = True) -> Path:
    """:func:`plot_episode` of a recorded episode; tracks only when the tracker made them."""
    show = tracks and scenario.sensor.perception == "tracker"
    return plot_episode(path, scenario, episode.truths, episode.events, episode.plans,
                        episode.tracks if show else (), title=title,
                        maps=getattr(episode, "maps", ()))


def _draw_map(ax: Axes, s: Scenario, maps: Sequence[OccupancyMap]) -> None:
    # The paper's plane as in its figures: x (local NED north) drawn right, y (east) up,
    # so the picture is the map seen from below (the paper's Fig. 6 axes).
    ax.set_xlim(-0.3, s.map.width + 0.3)
    ax.set_ylim(-0.3, s.map.height + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.add_patch(Rectangle((0, 0), s.map.width, s.map.height, fill=False, lw=1, color="0.4"))
    path = np.array([s.ugv.start, *s.waypoints])
    draw_static(ax, s, maps)
    ax.plot(*s.ugv.start, marker="o", ms=8, color="tab:blue", ls="none", label="start")
    ax.plot(path[1:, 0], path[1:, 1], marker="*", ms=14, color="gold", mec="k", ls="none",
            label="waypoints")


def _draw_obstacles(ax: Axes, truths: Sequence[WorldTruth], norm: Normalize) -> None:
    pts = np.array([(o.x, o.y, tr.t) for tr in truths for o in tr.obstacles]).reshape(-1, 3)
    ax.scatter(pts[:, 0], pts[:, 1], c=pts[:, 2], s=7, cmap=CMAP, norm=norm, marker="s",
               linewidths=0, label="obstacles (per frame, colour = time)")


def _draw_ugv(ax: Axes, truths: Sequence[WorldTruth], s: Scenario,
              norm: Normalize) -> PathCollection | None:
    pts = np.array([(tr.ugv.x, tr.ugv.y, tr.t) for tr in truths]).reshape(-1, 3)
    if not len(pts):
        return None
    return ax.scatter(pts[:, 0], pts[:, 1], c=pts[:, 2], s=16, cmap=CMAP, norm=norm,
                      edgecolors="tab:green", linewidths=0.6, label="UGV (per frame)")


def closest_approach(truths: Sequence[WorldTruth], s: Scenario) -> tuple[int, int, float] | None:
    """(frame index, obstacle id, body gap in m) of the episode's smallest gap."""
    best: tuple[int, int, float] | None = None
    for i, tr in enumerate(truths):
        for o in tr.obstacles:
            gap = math.hypot(tr.ugv.x - o.x, tr.ugv.y - o.y) - o.radius - s.ugv.radius
            if best is None or gap < best[2]:
                best = (i, o.id, gap)
    return best


def _draw_closest_approach(ax: Axes, truths: Sequence[WorldTruth], s: Scenario,
                           norm: Normalize) -> None:
    found = closest_approach(truths, s)
    if found is None:
        return
    i, oid, gap = found
    tr = truths[i]
    colour = matplotlib.colormaps[CMAP](norm(tr.t))
    for k, o in enumerate(tr.obstacles):
        ax.add_patch(Circle((o.x, o.y), o.radius, fill=False, ls="--", lw=1.2, ec=colour,
                            label=f"obstacles at closest approach (t={tr.t:.1f} s)"
                            if k == 0 else None))
    ax.add_patch(Circle((tr.ugv.x, tr.ugv.y), s.ugv.radius, fc=colour, ec="tab:green", lw=1.5,
                        alpha=0.8, label="UGV at closest approach"))
    near = next(o for o in tr.obstacles if o.id == oid)
    ax.plot([tr.ugv.x, near.x], [tr.ugv.y, near.y], color="red", lw=1.2,
            label=f"closest gap {gap:.2f} m (obstacle {oid})")
    _draw_footprint(ax, footprint_of(s.sensor, tr.uav).outline())


def _draw_footprint(ax: Axes, outline: np.ndarray) -> None:
    """The footprint's outline, in the legend only when some of it is in the picture: a
    footprint wider than the map (the paper's 8 m disc over 10 x 10 m) draws nothing."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    shown = MplPath(np.vstack((outline, outline[:1])), closed=True).intersects_bbox(
        Bbox.from_extents(x0, y0, x1, y1), filled=False)
    ax.add_patch(Polygon(outline, closed=True, fill=False, ls=":", lw=1, ec=UAV,
                         label="UAV footprint at closest approach" if shown else None))


def _draw_uav(ax: Axes, truths: Sequence[WorldTruth], s: Scenario) -> None:
    pts = np.array([(tr.uav.x, tr.uav.y) for tr in truths]).reshape(-1, 2)
    if not len(pts):
        return
    moved = float(np.ptp(pts, axis=0).max()) > 0.05
    ax.plot(pts[:, 0], pts[:, 1], "-" if moved else "^", color=UAV, lw=1, ms=7, alpha=0.8,
            label="UAV path" if moved else "UAV (hovering)")


def _draw_plans(ax: Axes, plans: Sequence[PlanState]) -> None:
    targets = np.array([p.intermediate_target for p in plans
                        if len(p.intermediate_target) == 2]).reshape(-1, 2)
    if len(targets):
        ax.plot(targets[:, 0], targets[:, 1], "+", ms=5, color="tab:purple", alpha=0.6,
                label="intermediate targets")


def _draw_tracks(ax: Axes, tracks: Sequence[TrackList]) -> None:
    pts = np.array([(tr.x, tr.y) for tl in tracks for tr in tl.tracks]).reshape(-1, 2)
    if len(pts):
        ax.plot(pts[:, 0], pts[:, 1], ".", ms=2, color="tab:orange", alpha=0.4, label="tracks")
    step = max(1, len(tracks) // 15)
    for tl in tracks[::step]:
        for tr in tl.tracks:
            cov = np.asarray(tr.covariance, dtype=float).reshape(4, 4)[:2, :2]
            _draw_ellipse(ax, (tr.x, tr.y), cov)


def _draw_ellipse(ax: Axes, centre: tuple[float, float], cov: np.ndarray) -> None:
    vals, vecs = np.linalg.eigh(cov)
    if not np.all(np.isfinite(vals)) or vals.max() <= 0:
        return
    vals = np.clip(vals, 0.0, None)
    angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    # 2-sigma ellipse: axes are 2 * 2 * sqrt(eigenvalue).
    ax.add_patch(Ellipse(centre, 4 * np.sqrt(vals[1]), 4 * np.sqrt(vals[0]), angle=angle,
                         fill=False, lw=0.5, color="tab:orange", alpha=0.45))


def _draw_events(ax: Axes, events: Sequence[WorldEvent], truths: Sequence[WorldTruth],
                 s: Scenario) -> None:
    by_tick = {tr.tick: tr for tr in truths}
    hits = [by_tick[e.tick] for e in events if e.kind == EventKind.COLLISION and e.tick in by_tick]
    for i, tr in enumerate(hits):
        ax.plot(tr.ugv.x, tr.ugv.y, "x", ms=14, mew=3, color="red",
                label="collision" if i == 0 else None)
