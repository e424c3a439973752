"""``cosim replay``: summarise a recorder's MCAP file (and optionally draw it)."""

from __future__ import annotations

import argparse
from typing import Any

from protocol.errors import CosimError, ExitCode

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("replay", help="summarise (and draw) a recorded run",
                       description="Read an MCAP file written by `cosim record` and print "
                                   "frames, outcome, duration, messages per key and decode "
                                   "drops. Files cut short by a crash are read up to their "
                                   "last whole chunk.")
    p.add_argument("recording", help="MCAP file, e.g. run.mcap")
    p.add_argument("--plot", metavar="PNG", help="draw the trajectories (paper Fig. 6 style)")
    p.add_argument("--tracks", action=argparse.BooleanOptionalAction, default=True,
                   help="overlay the recorded tracks on --plot (default: on)")
    p.add_argument("--to-foxglove", metavar="MCAP",
                   help="write a copy with the Foxglove channels (log time = simulation "
                        "time), e.g. of a recording made before the recorder wrote them")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from compose.record.replay import format_summary, read_recording  # mcap loads on use

    scenario, rec = read_recording(args.recording)
    print(format_summary(args.recording, rec))
    if args.to_foxglove:
        from compose.record.foxglove_convert import to_foxglove

        raw, channels = to_foxglove(args.recording, args.to_foxglove)
        print(f"wrote {args.to_foxglove}: {raw} raw messages, {channels} Foxglove channels")
    if args.plot:
        from compose.record.plot import plot_episode

        if scenario is None:
            raise CosimError(f"{args.recording} holds no scenario, so there is no map to draw")
        end_t = rec.truths[-1].t if rec.truths else 0.0
        out = plot_episode(args.plot, scenario, rec.truths, rec.events, rec.plans,
                           rec.tracks if args.tracks else (),
                           title=f"{scenario.name} run {rec.run or '?'}: {rec.outcome} "
                                 f"at {end_t:.1f} s")
        print(f"plot written to {out}")
    return ExitCode.SUCCESS
