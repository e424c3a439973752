"""Trajectory pictures in the style of the paper's Fig. 6.

Green dots: the UGV once per frame; black dots: the obstacles once per frame (far-apart
dots mean fast motion); stars: waypoints; a red cross: a collision. Optionally the
tracks the planner saw, with 2-sigma covariance ellipses, and its intermediate targets.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle, Ellipse, Rectangle  # noqa: E402

from protocol.messages import EventKind, PlanState, TrackList, WorldEvent, WorldTruth  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402

__all__ = ["Episode", "episode_figure", "plot_episode", "plot_recorded"]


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
                 tracks: Sequence[TrackList] = (), title: str = "") -> Path:
    """Draw one episode to ``path`` (PNG) and return the path."""
    fig = episode_figure(scenario, truths, events, plans, tracks, title)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def episode_figure(scenario: Scenario, truths: Sequence[WorldTruth],
                   events: Sequence[WorldEvent] = (), plans: Sequence[PlanState] = (),
                   tracks: Sequence[TrackList] = (), title: str = "") -> Figure:
    """The episode picture as a figure (the caller saves or renders and closes it)."""
    fig, ax = plt.subplots(figsize=(7, 7 * scenario.map.height / scenario.map.width + 1.2))
    _draw_map(ax, scenario)
    _draw_obstacles(ax, truths)
    if tracks:
        _draw_tracks(ax, tracks)
    _draw_ugv(ax, truths, scenario)
    _draw_plans(ax, plans)
    _draw_events(ax, events, truths, scenario)
    ax.set_title(title or scenario.name)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=4, fontsize=8,
              frameon=False)
    fig.tight_layout()
    return fig


def plot_recorded(path: str | Path, scenario: Scenario, episode: Episode, title: str,
                  tracks: bool = True) -> Path:
    """:func:`plot_episode` of a recorded episode; tracks only when the tracker made them."""
    show = tracks and scenario.sensor.perception == "tracker"
    return plot_episode(path, scenario, episode.truths, episode.events, episode.plans,
                        episode.tracks if show else (), title=title)


def _draw_map(ax: Axes, s: Scenario) -> None:
    # The paper's plane is (x, y) of local NED: x north drawn up, y east drawn right.
    ax.set_xlim(-0.3, s.map.width + 0.3)
    ax.set_ylim(-0.3, s.map.height + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.add_patch(Rectangle((0, 0), s.map.width, s.map.height, fill=False, lw=1, color="0.4"))
    path = np.array([s.ugv.start, *s.waypoints])
    ax.plot(path[:, 0], path[:, 1], ls="--", lw=0.8, color="tab:blue", label="global path")
    ax.plot(*s.ugv.start, marker="o", ms=8, color="tab:blue", ls="none", label="start")
    ax.plot(path[1:, 0], path[1:, 1], marker="*", ms=14, color="gold", mec="k", ls="none",
            label="waypoints")


def _draw_obstacles(ax: Axes, truths: Sequence[WorldTruth]) -> None:
    pts = np.array([(o.x, o.y) for tr in truths for o in tr.obstacles]).reshape(-1, 2)
    ax.plot(pts[:, 0], pts[:, 1], ".", ms=2.5, color="k", label="obstacles (per frame)")
    for o in truths[-1].obstacles if truths else ():
        ax.add_patch(Circle((o.x, o.y), o.radius, color="k", alpha=0.35))


def _draw_ugv(ax: Axes, truths: Sequence[WorldTruth], s: Scenario) -> None:
    pts = np.array([(tr.ugv.x, tr.ugv.y) for tr in truths]).reshape(-1, 2)
    ax.plot(pts[:, 0], pts[:, 1], ".", ms=3.5, color="tab:green", label="UGV (per frame)")
    if len(pts):
        ax.add_patch(Circle(tuple(pts[-1]), s.ugv.radius, color="tab:green", alpha=0.5))


def _draw_plans(ax: Axes, plans: Sequence[PlanState]) -> None:
    targets = np.array([p.intermediate_target for p in plans
                        if len(p.intermediate_target) == 2]).reshape(-1, 2)
    if len(targets):
        ax.plot(targets[:, 0], targets[:, 1], "+", ms=5, color="tab:purple", alpha=0.6,
                label="intermediate targets")


def _draw_tracks(ax: Axes, tracks: Sequence[TrackList]) -> None:
    pts = np.array([(tr.x, tr.y) for tl in tracks for tr in tl.tracks]).reshape(-1, 2)
    if len(pts):
        ax.plot(pts[:, 0], pts[:, 1], ".", ms=2, color="tab:orange", alpha=0.6, label="tracks")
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
                         fill=False, lw=0.6, color="tab:orange", alpha=0.8))


def _draw_events(ax: Axes, events: Sequence[WorldEvent], truths: Sequence[WorldTruth],
                 s: Scenario) -> None:
    by_tick = {tr.tick: tr for tr in truths}
    hits = [by_tick[e.tick] for e in events if e.kind == EventKind.COLLISION and e.tick in by_tick]
    for i, tr in enumerate(hits):
        ax.plot(tr.ugv.x, tr.ugv.y, "x", ms=14, mew=3, color="red",
                label="collision" if i == 0 else None)
