"""``cosim up`` and ``cosim demo``: a mission as separate processes over Zenoh."""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from protocol.errors import OUTCOME_EXIT, CosimError, ExitCode

if TYPE_CHECKING:  # the launcher (Zenoh) and the planners load when a mission starts
    from compose.run.mission import UpOptions
    from protocol.scenario import Scenario

__all__ = ["add_parser", "options_of", "placement", "run_up"]


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", help="run name (key namespace cosim/<run>/; default: random)")
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument("--mode", choices=["lockstep", "realtime"],
                   help="timing mode (default: the scenario's timing.mode)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field, e.g. --set obstacles.count=8 (repeatable)")
    p.add_argument("--record", metavar="MCAP", help="record every message to this MCAP file "
                                                    "(MAVLink also to a .tlog beside it)")
    p.add_argument("--router", action="store_true",
                   help="start a Zenoh router and join every process to it as a client")
    p.add_argument("--secure", nargs="?", const="", metavar="CERTS",
                   help="TLS with mutual auth on every link and an ACL per process identity; "
                        "CERTS: a `cosim certs` folder (default: new ones in the log "
                        "folder's certs/, their private keys removed when the run ends)")
    p.add_argument("--log-dir", help="where the processes' logs go (default: a temp folder)")
    p.add_argument("--process-log-level", default="INFO",
                   choices=["DEBUG", "INFO", "WARNING", "ERROR"],
                   help="--log-level of every process the run starts (default: %(default)s)")
    p.add_argument("--transport", choices=["auto", "lowlatency", "default"], default="auto",
                   help="Zenoh transport of every process: lowlatency (no fragmentation: "
                        "track lists up to ~50 kB), default, or auto (lowlatency for peer "
                        "runs of up to 100 obstacles; default: %(default)s)")
    p.add_argument("--sockets", choices=["auto", "unix", "tcp"], default="auto",
                   help="how the run's processes reach each other: unix (Unix domain "
                        "sockets; world_sim keeps its TCP port for tools started by hand), "
                        "tcp (loopback TCP), or auto (unix unless --secure or --router; "
                        "default: %(default)s)")
    p.add_argument("--cpu", default="auto", metavar="auto|none|N",
                   help="the CPU a lockstep run's three processes share: auto (the first "
                        "this process may use, on a host with two or more), none (where "
                        "the scheduler likes, e.g. for two runs at once), or its number "
                        "(default: %(default)s)")
    p.add_argument("--ros2", nargs="?", const=0, type=int, metavar="DOMAIN",
                   help="bridge the run to ROS 2 on this DDS domain (default 0): cosim-ros2, "
                        "needs the [ros2] extra (docs/ros2.md)")
    p.add_argument("--commander", choices=["planner", "ros2"], default="planner",
                   help="who drives the UGV: ugv_planner, or /cmd_vel through the ROS 2 "
                        "bridge (no planner is started; default: %(default)s)")
    p.add_argument("--ros2-readers", type=int, default=0, metavar="N",
                   help="frame 0 waits until N DDS readers match the bridge's topics "
                        "(default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no per-second status lines")
    p.add_argument("--view", action="store_true",
                   help="serve the run live to Foxglove on ws://127.0.0.1:VIEW_PORT (Foxglove "
                        "app: Open connection -> Foxglove WebSocket); needs the [view] extra")
    p.add_argument("--view-port", type=int, default=8765, metavar="PORT",
                   help="the view's WebSocket port (default: %(default)s; 0: any free one)")
    p.add_argument("--view-rate", type=float, default=1.0, metavar="X",
                   help="lockstep runs are played to the view at X times simulated speed, "
                        "from the first client's subscription (default: %(default)s)")
    p.add_argument("--view-wait", type=float, default=60.0, metavar="S",
                   help="lockstep: play the view after S s without a client (0: at once; "
                        "default: %(default)s)")


def add_parser(sub: Any) -> None:
    p = sub.add_parser("up", help="run a mission as separate processes over Zenoh",
                       description="Start world_sim, uav_observer and ugv_planner as OS "
                                   "processes (Zenoh peers on this host), run the mission, "
                                   "print a status line per second and the outcome. Exit: "
                                   "0 success, 3 collision, 4 timeout, 2 bad input, "
                                   "5 a peer never came up, 6 a process died, "
                                   "7 the recording missed frames, 130 interrupted.")
    p.add_argument("scenario", help="scenario TOML file, or the name of a shipped one "
                                    "(cosim scenarios), e.g. paper")
    p.add_argument("--plot", metavar="PNG", help="draw the episode at the end")
    _common(p)
    p.add_argument("--connect", metavar="ENDPOINT",
                   help="a fleet across hosts: join the Zenoh router already listening "
                        "here (cosim-router) as a client, e.g. tls/10.0.0.1:7447")
    p.add_argument("--only", metavar="PARTS",
                   help="a fleet across hosts: start only these parts here, comma-separated: "
                        "world, drones, drone:ID, ugvs, ugv:ID (default: all; needs "
                        "--connect or --router)")
    p.set_defaults(handler=run_up)
    d = sub.add_parser("demo", help="cosim up on the paper's scenario, with a plot",
                       description="The paper's corner-to-corner mission as separate "
                                   "processes, the UGV planning on the helper drone's "
                                   "Kalman tracks (sensor.perception = tracker), drawn to "
                                   "--plot (default: demo.png), seed 1 (the avoidance at "
                                   "work; --seed N for any other). Exit status 0 whenever the "
                                   "episode ran, whatever its outcome (cosim up reports the "
                                   "outcome in its exit status).")
    d.add_argument("--scenario", default=None,
                   help="scenario TOML file or shipped name (default: paper)")
    d.add_argument("--plot", default="demo.png", metavar="PNG",
                   help="draw the episode here (default: %(default)s)")
    _common(d)
    d.set_defaults(handler=run_demo)


def _scenario(text: str, sets: Sequence[str], seed: int | None, mode: str | None
              ) -> Scenario:
    from compose.cli.overrides import apply_overrides
    from compose.run.shipped import load_named
    from protocol.links import check_links
    from uav_observer.sensors import make_sensor
    from ugv_planner.registry import make_planner

    scenario = apply_overrides(load_named(text), sets, seed)
    from protocol.fleet import is_fleet
    from protocol.fleet_processes import refuse_processes

    if mode:
        scenario = apply_overrides(scenario, [f'timing.mode="{mode}"'])
    refuse_processes(scenario)
    if is_fleet(scenario):
        from compose.run.fleet_inprocess import check_planners

        check_planners(scenario)  # every UGV's planner, before anything starts
    else:
        make_planner(scenario)  # a bad plug-in name or params fails here, before anything starts
    make_sensor(scenario.sensor)  # likewise a bad sensor.footprint
    check_links(scenario)  # and a bad link fault
    return scenario


def options_of(args: argparse.Namespace) -> UpOptions:
    """The flags of ``up`` / ``demo`` as the mission's options (a bad --cpu fails here)."""
    from compose.run.mission import UpOptions, ViewOptions

    where = placement(args)
    bridge = _ros2(args, args.secure is not None)  # a bad --ros2 fails here too
    view = (ViewOptions(port=args.view_port, rate=args.view_rate, wait=args.view_wait)
            if args.view else None)
    return UpOptions(run=args.run, record=_path(args.record), router=args.router,
                     secure=args.secure is not None, certs=_path(args.secure or None),
                     log_dir=_path(args.log_dir), log_level=args.process_log_level,
                     lowlatency=where["lowlatency"], cpu=where["cpu"], quiet=args.quiet,
                     sockets=args.sockets,
                     view=view, plot=_path(args.plot),
                     ros2=None if bridge.get("ros2") is None else tuple(bridge["ros2"]),
                     planner=bridge.get("planner", True))


def _path(text: str | None) -> Path | None:
    return None if text is None else Path(text)


def run_up(args: argparse.Namespace) -> int:
    from compose.run import mission
    from compose.run.inprocess import no_global_path

    scenario = _scenario(args.scenario, args.set, args.seed, args.mode)
    from protocol.fleet import is_fleet

    if is_fleet(scenario):
        return _up_fleet(scenario, args)
    for name in ("connect", "only"):
        if getattr(args, name) is not None:
            raise CosimError(f"--{name} {getattr(args, name)}: a fleet's option, and "
                             f"{scenario.name!r} is not a fleet (docs/guide/fleet.md)")
    options = options_of(args)
    if (problem := no_global_path(scenario)) is not None:
        print(problem, file=sys.stderr)
        return ExitCode.NO_GLOBAL_PATH
    return mission.run_up(scenario, options)


FLEET_NOT_YET = ("ros2", "view", "plot")
"""``cosim up`` flags a fleet does not take yet."""


def _up_fleet(scenario: Scenario, args: argparse.Namespace) -> int:
    """A fleet as processes (compose.run.fleet_up): the outcome per vehicle and fleet."""
    import uuid

    from compose.run.fleet_up import report, up_fleet
    from protocol.fleet_processes import select_processes
    from protocol.shell.session import check_endpoint

    for name in FLEET_NOT_YET:
        if getattr(args, name) not in (None, False):
            raise CosimError(f"--{name}: not built for a fleet yet (docs/guide/fleet.md)")
    if args.sockets == "unix":  # a fleet's processes may run on several hosts
        raise CosimError("--sockets unix: a fleet's processes talk over TCP "
                         "(docs/guide/fleet.md)")
    only = args.only.split(",") if args.only is not None else None
    _check_hosts(args, only)
    if only is not None:
        select_processes(scenario, only)  # a bad part fails here, before anything starts
    if args.connect is not None:
        check_endpoint(args.connect)
    result = up_fleet(scenario, args.run or f"run-{uuid.uuid4().hex[:8]}",
                      log_dir=args.log_dir, log_level=args.process_log_level,
                      status=None if args.quiet else print, record=args.record,
                      secure=args.secure or None, new_certs=args.secure == "",
                      router=args.router, connect=args.connect, only=only)
    print(report(result))
    return result.exit_code


def _check_hosts(args: argparse.Namespace, only: list[str] | None) -> None:
    """A fleet across hosts: --connect or --router, not both; --only and --connect
    need a shared run name and (under --secure) a shared certificates folder."""
    if args.connect is not None and args.router:
        raise CosimError(f"--connect {args.connect}: joins a router already running; "
                         "--router starts one here: give one of them")
    if only is not None and args.connect is None and not args.router:
        raise CosimError(f"--only {args.only}: the other parts run elsewhere, joined "
                         "through a router: add --connect ENDPOINT (or --router here)")
    if args.connect is not None and args.run is None:
        raise CosimError(f"--connect {args.connect}: every host must name the same run: "
                         "add --run NAME")
    if args.connect is not None and args.secure == "":
        raise CosimError(f"--connect {args.connect}: --secure needs the folder every host "
                         "shares (one CA): --secure CERTS")


def placement(args: argparse.Namespace) -> dict[str, Any]:
    """``up``'s ``lowlatency`` and ``cpu`` from ``--transport`` and ``--cpu``."""
    lowlatency = {"auto": None, "lowlatency": True, "default": False}[args.transport]
    if args.cpu in ("auto", "none"):
        return {"lowlatency": lowlatency, "cpu": None if args.cpu == "none" else "auto"}
    allowed = sorted(os.sched_getaffinity(0))
    try:
        cpu = int(args.cpu)
    except ValueError:
        raise CosimError(f"--cpu: expected auto, none or a CPU number, got {args.cpu!r}") \
            from None
    if cpu not in allowed:
        raise CosimError(f"--cpu {cpu}: not a CPU this process may use "
                         f"({', '.join(map(str, allowed))})")
    return {"lowlatency": lowlatency, "cpu": cpu}


def _ros2(args: argparse.Namespace, secure: bool) -> dict[str, Any]:
    """``up``'s ``ros2`` (the bridge's arguments) and ``planner`` from --ros2, --commander."""
    if args.ros2 is None:
        if args.commander == "ros2":
            raise CosimError("--commander ros2 needs --ros2 [DOMAIN]: the bridge commands")
        return {}
    if importlib.util.find_spec("cyclonedds") is None:
        raise CosimError('--ros2 needs cyclonedds: pip install -e ".[ros2]"')
    from ros2_bridge.process import parse_domain

    try:
        parse_domain(str(args.ros2))
    except ValueError as exc:
        raise CosimError(f"--ros2 {exc}") from None
    bridge = ["--domain", str(args.ros2), "--wait-readers", str(args.ros2_readers)]
    return {"ros2": bridge + (["--command"] if args.commander == "ros2" else []),
            "planner": args.commander == "planner"}



DEMO_SEED = 1
"""The demo's default episode: with the tracker, the paper's planner detours around the
obstacles and reaches the goal, where the straight-line planner collides
(tests/unit/compose/test_demo_seed.py checks both in-process, which lockstep equals bit
for bit)."""
PICTURE = ("what {plot} shows: the UGV (green-edged dots) and the obstacles (small squares) "
           "once per frame, coloured by time (colour bar); dashed circles are where every "
           "obstacle was at the closest approach, the red line that gap; orange, the drone's "
           "Kalman tracks with 2-sigma ellipses; purple +, the planner's intermediate "
           "targets (its detours).")
ABOUT_SEED = ("seed 1: the paper's planner detours and reaches the goal; without avoidance "
              "(--set planner.name=straight) it collides. Other seeds collide now and then "
              "(--seed 2 shows one); the success ratios over many seeds are in "
              "docs/results/.")


def run_demo(args: argparse.Namespace) -> int:
    from compose.run import mission

    default = args.scenario is None and args.seed is None and not args.set
    sets = ['sensor.perception="tracker"', *args.set]  # the user's --set wins
    seed = DEMO_SEED if args.seed is None else args.seed
    from compose.run.shipped import shipped

    scenario = _scenario(args.scenario or str(shipped()["paper"]), sets, seed, args.mode)
    code = mission.run_up(scenario, options_of(args))
    if code in OUTCOME_EXIT.values():
        print(PICTURE.format(plot=args.plot))
        if default:
            print(ABOUT_SEED)
    return ExitCode.SUCCESS if code in OUTCOME_EXIT.values() else code
