"""``cosim run``: one episode, printed as its outcome (and optionally drawn)."""

from __future__ import annotations

import argparse
import sys
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from protocol.errors import OUTCOME_EXIT, CosimError, ExitCode

if TYPE_CHECKING:  # the episode machinery (scipy, filterpy, zenoh) loads when run runs
    from compose.run.inprocess import EpisodeResult
    from protocol.scenario import Scenario

__all__ = ["Drawing", "add_parser", "check_drawing", "format_result", "run_one"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("run", help="run one episode and print its outcome",
                       description="Run one episode of SCENARIO and print the outcome "
                                   "(success / collision / timeout), time, path length and "
                                   "minimum separation. Exit status: 0 success, 3 collision, "
                                   "4 timeout, 2 bad input.")
    p.add_argument("scenario", help="scenario TOML file, e.g. compose/scenarios/paper.toml, "
                                    "or a shipped one's name, e.g. paper")
    p.add_argument("--inprocess", action="store_true",
                   help="wire the cores together in this process (no Zenoh); without it "
                        "the episode runs as separate processes, as `cosim up --quiet`")
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field, e.g. --set obstacles.count=8 (repeatable)")
    p.add_argument("--plot", metavar="PNG", help="draw the trajectories (paper Fig. 6 style)")
    p.add_argument("--tracks", action=argparse.BooleanOptionalAction, default=True,
                   help="overlay the tracks with covariance ellipses on --plot when the "
                        "tracker is in the loop (default: on)")
    p.add_argument("--animate", metavar="GIF|MP4",
                   help="render the episode frame by frame (.gif with pillow, .mp4 with ffmpeg)")
    p.add_argument("--animate-stride", type=int, metavar="N",
                   help="one animation frame per N episode frames (default: the smallest N "
                        "that keeps it within 150 frames); the animation has "
                        "ceil(frames / N) frames")
    p.set_defaults(handler=run)


def format_result(r: EpisodeResult) -> str:
    return (f"outcome={r.outcome} time={r.time:.1f}s ticks={r.ticks} "
            f"path_length={r.path_length:.2f}m min_separation={r.min_separation:.3f}m "
            f"planner_time={r.planner_time * 1e6:.0f}us/frame")


@dataclass(frozen=True, slots=True)
class Drawing:
    """What to draw of the episode: --plot, --tracks, --animate, --animate-stride."""

    plot: Path | None = None
    tracks: bool = True
    animate: Path | None = None
    stride: int | None = None

    @property
    def wanted(self) -> bool:
        return self.plot is not None or self.animate is not None


def run(args: argparse.Namespace) -> int:
    from compose.cli.overrides import apply_overrides
    from compose.run.shipped import load_named

    scenario = apply_overrides(load_named(args.scenario), args.set, args.seed)
    drawing = Drawing(plot=None if args.plot is None else Path(args.plot), tracks=args.tracks,
                      animate=None if args.animate is None else Path(args.animate),
                      stride=args.animate_stride)
    check_drawing(drawing)
    return run_one(scenario, drawing, inprocess=args.inprocess)


def check_drawing(drawing: Drawing) -> None:
    """Refuse, before the episode runs, what the drawing would refuse after it."""
    if drawing.stride is not None and drawing.stride < 1:
        raise CosimError("--animate-stride must be >= 1")
    if drawing.animate is None:
        return
    suffix = drawing.animate.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise CosimError(f"--animate {drawing.animate}: write a .gif or an .mp4")
    if suffix == ".mp4":
        from matplotlib import animation  # only for an .mp4

        if not animation.FFMpegWriter.isAvailable():
            raise CosimError(f"--animate {drawing.animate}: an .mp4 needs ffmpeg on PATH "
                             "(install it, or write a .gif)")


def run_one(scenario: Scenario, drawing: Drawing, inprocess: bool) -> int:
    """One episode (in this process, or as separate processes), printed and drawn."""
    from compose.run.fleet_inprocess import format_fleet, run_fleet_episode
    from compose.run.inprocess import no_global_path, run_episode
    from protocol.fleet import is_fleet
    from protocol.links import check_links
    from uav_observer.sensors import make_sensor
    from ugv_planner.registry import make_planner

    if not inprocess and is_fleet(scenario):
        return _run_fleet_processes(scenario, drawing)
    if not inprocess:
        make_planner(scenario)  # one line, exit 2, before any process starts
        make_sensor(scenario.sensor)  # likewise a bad sensor.footprint
        check_links(scenario)  # and a bad link fault
        if (problem := no_global_path(scenario)) is not None:
            print(problem, file=sys.stderr)
            return ExitCode.NO_GLOBAL_PATH
        return _run_processes(scenario, drawing)
    if is_fleet(scenario):
        if drawing.animate is not None:
            raise CosimError("--animate: a fleet episode is not animated yet; --plot draws it")
        fleet = run_fleet_episode(scenario, record=drawing.plot is not None)
        print(format_fleet(fleet))
        if drawing.plot is not None:
            from compose.run.fleet_plot import draw_fleet

            draw_fleet(scenario, fleet, drawing.plot)
        return OUTCOME_EXIT.get(fleet.outcome, ExitCode.BAD_INPUT)
    result = run_episode(scenario, record=drawing.wanted)
    print(format_result(result))
    title = f"{scenario.name} seed {scenario.seed}: {result.outcome} at {result.time:.1f} s"
    if result.recording is not None:
        _draw(drawing, scenario, result.recording, title)
    return OUTCOME_EXIT[result.outcome]


def _draw(drawing: Drawing, scenario: Scenario, episode: Any, title: str) -> None:
    """--plot and --animate of a recorded episode (matplotlib loads only here)."""
    if drawing.plot is not None:
        from compose.record.plot import plot_recorded

        out = plot_recorded(drawing.plot, scenario, episode, tracks=drawing.tracks,
                            title=title)
        print(f"plot written to {out}")
    if drawing.animate is not None:
        from compose.record.animate import animate_episode

        path, frames = animate_episode(drawing.animate, scenario, episode.truths,
                                       episode.plans, title=title, stride=drawing.stride,
                                       maps=getattr(episode, "maps", ()))
        print(f"animation written to {path} ({frames} frames of {len(episode.truths)})")


def _run_fleet_processes(scenario: Scenario, drawing: Drawing) -> int:
    """A fleet as processes (compose.run.fleet_up), its outcome per vehicle and fleet."""
    from compose.run.fleet_inprocess import check_planners
    from compose.run.fleet_up import report, up_fleet
    from protocol.fleet_processes import refuse_processes

    if drawing.animate is not None:
        raise CosimError("--animate: a fleet episode is not animated yet; --plot draws it")
    refuse_processes(scenario)
    check_planners(scenario)
    run = f"run-{uuid.uuid4().hex[:8]}"
    logs = Path(tempfile.mkdtemp(prefix=f"cosim-{run}-"))
    record = logs / "fleet.mcap" if drawing.plot is not None else None  # drawn from it
    result = up_fleet(scenario, run, log_dir=logs, status=None,
                      record=None if record is None else str(record))
    print(report(result))
    if drawing.plot is not None and record is not None and record.exists():
        from compose.run.fleet_plot import draw_fleet, recorded_fleet

        draw_fleet(scenario, recorded_fleet(scenario, record, run, result.outcome,
                                            result.ends), drawing.plot)
    return result.exit_code


def _run_processes(scenario: Scenario, drawing: Drawing) -> int:
    from compose.run.launcher import up

    result = up(scenario, f"run-{uuid.uuid4().hex[:8]}", status=None)
    c = result.collector
    last = c.truths[-1] if c.truths else None
    print(f"outcome={result.outcome} time={last.t if last else 0.0:.1f}s "
          f"ticks={last.tick if last else 0} (processes; {result.logs})")
    if c.truths:
        _draw(drawing, scenario, c, f"{scenario.name} seed {scenario.seed} (processes): "
                                    f"{result.outcome}")
    return OUTCOME_EXIT.get(result.outcome, result.exit_code)
