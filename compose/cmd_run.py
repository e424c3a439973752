"""``cosim run``: one episode, printed as its outcome (and optionally drawn)."""

from __future__ import annotations

import argparse
import uuid
from typing import Any

from compose.inprocess import EpisodeResult, run_episode
from compose.launcher import EXIT_CODES, up
from compose.overrides import apply_overrides
from compose.plot import plot_recorded
from protocol.scenario import Scenario, load_scenario
from ugv_planner.registry import make_planner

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
    p.set_defaults(handler=run)


def format_result(r: EpisodeResult) -> str:
    return (f"outcome={r.outcome} time={r.time:.1f}s ticks={r.ticks} "
            f"path_length={r.path_length:.2f}m min_separation={r.min_separation:.3f}m "
            f"planner_time={r.planner_time * 1e6:.0f}us/frame")


def run(args: argparse.Namespace) -> int:
    scenario = apply_overrides(load_scenario(args.scenario), args.set, args.seed)
    if not args.inprocess:
        make_planner(scenario)  # one line, exit 2, before any process starts
        return _run_processes(scenario, args)
    result = run_episode(scenario, record=bool(args.plot))
    print(format_result(result))
    if args.plot and result.recording is not None:
        out = plot_recorded(args.plot, scenario, result.recording, tracks=args.tracks,
                            title=f"{scenario.name} seed {scenario.seed}: {result.outcome} "
                                  f"at {result.time:.1f} s")
        print(f"plot written to {out}")
    return EXIT_CODES[result.outcome]


def _run_processes(scenario: Scenario, args: argparse.Namespace) -> int:
    result = up(scenario, f"run-{uuid.uuid4().hex[:8]}", status=None)
    c = result.collector
    last = c.truths[-1] if c.truths else None
    print(f"outcome={result.outcome} time={last.t if last else 0.0:.1f}s "
          f"ticks={last.tick if last else 0} (processes; logs in {result.log_dir})")
    if args.plot and c.truths:
        out = plot_recorded(args.plot, scenario, c, tracks=args.tracks,
                            title=f"{scenario.name} seed {scenario.seed} (processes): "
                                  f"{result.outcome}")
        print(f"plot written to {out}")
    return EXIT_CODES.get(result.outcome, result.exit_code)
