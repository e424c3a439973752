"""An episode rendered frame by frame (GIF through pillow, MP4 through ffmpeg).

Each animation frame shows episode frame k: the obstacles and the UGV as bodies, the UGV's
path so far, the UAV and its footprint, the planner's intermediate target and the time.
One animation frame per ``stride`` episode frames: by default the smallest stride that
keeps the animation within ``MAX_FRAMES`` frames, so it has ceil(frames / stride) frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.artist import Artist  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

from compose.record.terrain_layer import draw_static  # noqa: E402
from protocol.errors import CosimError  # noqa: E402
from protocol.maps import OccupancyMap  # noqa: E402
from protocol.messages import PlanState, WorldTruth  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402
from uav_observer import make_sensor  # noqa: E402

__all__ = ["MAX_FRAMES", "animate_episode", "stride_for"]

MAX_FRAMES = 150
"""Animation frames at most with the default stride (15 s at 10 frames/s)."""


def stride_for(frames: int, max_frames: int = MAX_FRAMES) -> int:
    """The smallest stride that shows ``frames`` episode frames in ``max_frames``."""
    return max(1, math.ceil(frames / max_frames))


def _writer(path: Path, fps: int) -> animation.AbstractMovieWriter:
    suffix = path.suffix.lower()
    if suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    if suffix == ".mp4":
        if not animation.FFMpegWriter.isAvailable():
            raise CosimError(f"{path}: an .mp4 needs ffmpeg on PATH (or write a .gif)")
        return animation.FFMpegWriter(fps=fps)
    raise CosimError(f"{path}: --animate writes .gif or .mp4, not {suffix or 'no suffix'!r}")


def animate_episode(path: str | Path, scenario: Scenario, truths: Sequence[WorldTruth],
                    plans: Sequence[PlanState] = (), title: str = "",
                    stride: int | None = None, fps: int = 10,
                    maps: Sequence[OccupancyMap] = ()) -> tuple[Path, int]:
    """Write the animation; return its path and its number of frames. ``maps``: the
    drone's maps, the last one drawn under the episode; with a plan record's r_ca its
    critical area is drawn around the UGV and the r_ca printed with the time."""
    out = Path(path)
    writer = _writer(out, fps)  # a bad suffix fails before any drawing
    if not truths:
        raise CosimError("the episode has no frames to animate")
    step = stride or stride_for(len(truths))
    ticks = list(range(0, len(truths), step))
    fig, ax = plt.subplots(figsize=(6, 6 * scenario.map.height / scenario.map.width + 0.6))
    w, h = scenario.map.width, scenario.map.height
    ax.set(xlim=(-0.3, w + 0.3), ylim=(-0.3, h + 0.3), aspect="equal", xlabel="x (m)",
           ylabel="y (m)")
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=1, color="0.4"))
    draw_static(ax, scenario, maps)
    ax.plot(*zip(*scenario.waypoints, strict=True), "*", ms=12, color="gold", mec="k")
    first = truths[0]
    bodies = [Circle((o.x, o.y), o.radius, color="k", alpha=0.8) for o in first.obstacles]
    ugv = Circle((first.ugv.x, first.ugv.y), scenario.ugv.radius, color="tab:green")
    sensor = make_sensor(scenario.sensor)
    footprint = Polygon(sensor.footprint(first.uav).outline(), closed=True,
                        fill=False, ls=":", ec="tab:brown")
    critical = Circle((first.ugv.x, first.ugv.y), 0.0, fill=False, ls="--", lw=0.8,
                      ec="tab:green")
    for patch in (*bodies, ugv, footprint, critical):
        ax.add_patch(patch)
    trail, = ax.plot([], [], "-", color="tab:green", lw=1.2)
    uav, = ax.plot([], [], "^", color="tab:brown", ms=8)
    target, = ax.plot([], [], "+", ms=10, mew=2, color="tab:purple")
    clock = ax.set_title("")
    by_tick = {p.tick: p for p in plans}

    def draw(k: int) -> list[Artist]:
        tr = truths[k]
        for body, o in zip(bodies, tr.obstacles, strict=False):
            body.set_center((o.x, o.y))
        ugv.set_center((tr.ugv.x, tr.ugv.y))
        trail.set_data([t.ugv.x for t in truths[:k + 1]], [t.ugv.y for t in truths[:k + 1]])
        uav.set_data([tr.uav.x], [tr.uav.y])
        footprint.set_xy(sensor.footprint(tr.uav).outline())
        plan = by_tick.get(tr.tick)
        aim = plan.intermediate_target if plan and len(plan.intermediate_target) == 2 else ()
        target.set_data(aim[:1], aim[1:])
        radius = plan.critical_radius if plan is not None else 0.0
        critical.set_center((tr.ugv.x, tr.ugv.y))
        critical.set_radius(radius)
        shown = f"  r_ca {radius:g} m" if radius > 0 else ""
        clock.set_text(f"{title or scenario.name}\nt = {tr.t:4.1f} s  frame {tr.tick}{shown}")
        return [*bodies, ugv, trail, uav, footprint, critical, target, clock]

    out.parent.mkdir(parents=True, exist_ok=True)
    anim = animation.FuncAnimation(fig, draw, frames=ticks, blit=False)
    try:
        anim.save(out, writer=writer, dpi=80)
    finally:
        plt.close(fig)
    return out, len(ticks)
