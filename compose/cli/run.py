"""``cosim run``: one episode, printed as its outcome (and optionally drawn)."""

from __future__ import annotations

import argparse
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any

from protocol.errors import OUTCOME_EXIT, CosimError

if TYPE_CHECKING:  # the episode machinery (scipy, filterpy, zenoh) loads when run runs
    from compose.run.inprocess import EpisodeResult
    from protocol.scenario import Scenario

__all__ = ["add_parser", "format_result"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("run", help="run one episode and print its outcome",
                       description="Run one episode of SCENARIO and print the outcome "
                                   "(success / collision / timeout), time, path length and "
                                   "minimum separation. Exit status: 0 success, 3 collision, "
                                   "4 timeout, 2 bad input.")
    p.add_argument("scenario", help="scenario TOML file, e.g. compose/scenarios/paper.toml")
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


def run(args: argparse.Namespace) -> int:
    from compose.cli.overrides import apply_overrides
    from compose.run.inprocess import run_episode
    from protocol.links import check_links
    from protocol.scenario import load_scenario
    from uav_observer.sensors import make_sensor
    from ugv_planner.registry import make_planner

    scenario = apply_overrides(load_scenario(args.scenario), args.set, args.seed)
    if args.animate_stride is not None and args.animate_stride < 1:
        raise CosimError("--animate-stride must be >= 1")
    if args.animate and Path(args.animate).suffix.lower() not in (".gif", ".mp4"):
        raise CosimError(f"--animate {args.animate}: write a .gif or an .mp4")
    if not args.inprocess:
        make_planner(scenario)  # one line, exit 2, before any process starts
        make_sensor(scenario.sensor)  # likewise a bad sensor.footprint
        check_links(scenario)  # and a bad link fault
        return _run_processes(scenario, args)
    result = run_episode(scenario, record=bool(args.plot or args.animate))
    print(format_result(result))
    title = f"{scenario.name} seed {scenario.seed}: {result.outcome} at {result.time:.1f} s"
    if result.recording is not None:
        _draw(args, scenario, result.recording, title)
    return OUTCOME_EXIT[result.outcome]


def _draw(args: argparse.Namespace, scenario: Scenario, episode: Any, title: str) -> None:
    """--plot and --animate of a recorded episode (matplotlib loads only here)."""
    if args.plot:
        from compose.record.plot import plot_recorded

        out = plot_recorded(args.plot, scenario, episode, tracks=args.tracks, title=title)
        print(f"plot written to {out}")
    if args.animate:
        from compose.record.animate import animate_episode

        path, frames = animate_episode(args.animate, scenario, episode.truths, episode.plans,
                                       title=title, stride=args.animate_stride)
        print(f"animation written to {path} ({frames} frames of {len(episode.truths)})")


def _run_processes(scenario: Scenario, args: argparse.Namespace) -> int:
    from compose.run.launcher import up

    result = up(scenario, f"run-{uuid.uuid4().hex[:8]}", status=None)
    c = result.collector
    last = c.truths[-1] if c.truths else None
    print(f"outcome={result.outcome} time={last.t if last else 0.0:.1f}s "
          f"ticks={last.tick if last else 0} (processes; {result.logs})")
    if c.truths:
        _draw(args, scenario, c, f"{scenario.name} seed {scenario.seed} (processes): "
                                 f"{result.outcome}")
    return OUTCOME_EXIT.get(result.outcome, result.exit_code)
