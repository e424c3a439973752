"""``cosim up`` and ``cosim demo``: a mission as separate processes over Zenoh."""

from __future__ import annotations

import argparse
import importlib.util
import os
import signal
import socket
import tempfile
import uuid
from importlib import resources
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from compose.record.tlog import vehicle_paths
from protocol.errors import OUTCOME_EXIT, CosimError, ExitCode

if TYPE_CHECKING:  # the launcher (Zenoh) and the planners load when a mission starts
    from compose.run.launcher import UpResult
    from protocol.scenario import Scenario

__all__ = ["add_parser", "placement", "run_up"]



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
                        "CERTS from `cosim certs` (default: new ones in the log folder)")
    p.add_argument("--log-dir", help="where the processes' logs go (default: a temp folder)")
    p.add_argument("--process-log-level", default="INFO",
                   choices=["DEBUG", "INFO", "WARNING", "ERROR"],
                   help="--log-level of every process the run starts (default: %(default)s)")
    p.add_argument("--transport", choices=["auto", "lowlatency", "default"], default="auto",
                   help="Zenoh transport of every process: lowlatency (no fragmentation: "
                        "track lists up to ~50 kB), default, or auto (lowlatency for peer "
                        "runs of up to 100 obstacles; default: %(default)s)")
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


def add_parser(sub: Any) -> None:
    p = sub.add_parser("up", help="run a mission as separate processes over Zenoh",
                       description="Start world_sim, uav_observer and ugv_planner as OS "
                                   "processes (Zenoh peers on loopback), run the mission, "
                                   "print a status line per second and the outcome. Exit: "
                                   "0 success, 3 collision, 4 timeout, 2 bad input, "
                                   "5 a peer never came up, 6 a process died, "
                                   "7 the recording missed frames, 130 interrupted.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--plot", metavar="PNG", help="draw the episode at the end")
    _common(p)
    p.set_defaults(handler=run_up)
    d = sub.add_parser("demo", help="cosim up on the paper's scenario, with a plot",
                       description="The paper's corner-to-corner mission as separate "
                                   "processes, the UGV planning on the helper drone's "
                                   "Kalman tracks (sensor.perception = tracker), drawn to "
                                   "--plot (default: demo.png), seed 1 (the avoidance at "
                                   "work; --seed N for any other). Exit status 0 whenever the "
                                   "episode ran, whatever its outcome (cosim up reports the "
                                   "outcome in its exit status).")
    d.add_argument("--scenario", default=None, help="scenario (default: the paper's)")
    d.add_argument("--plot", default="demo.png", metavar="PNG",
                   help="draw the episode here (default: %(default)s)")
    _common(d)
    d.set_defaults(handler=run_demo)


def _scenario(path: str, args: argparse.Namespace) -> Scenario:
    from compose.cli.overrides import apply_overrides
    from protocol.scenario import load_scenario
    from ugv_planner.registry import make_planner

    scenario = apply_overrides(load_scenario(path), args.set, args.seed)
    if args.mode:
        scenario = apply_overrides(scenario, [f'timing.mode="{args.mode}"'])
    make_planner(scenario)  # a bad plug-in name or params fails here, before anything starts
    return scenario


def run_up(args: argparse.Namespace) -> int:
    from compose.run.launcher import up
    from protocol.keys import RunKeys

    scenario = _scenario(args.scenario, args)
    where = placement(args)  # a bad --cpu fails here, before anything starts
    run = args.run or f"run-{uuid.uuid4().hex[:8]}"
    RunKeys(run)  # a bad name fails here, before anything starts
    if args.record:
        _check_output(Path(args.record))
    secure = _secure_folder(args)
    where.update(_ros2(args, secure))  # a bad --ros2 fails here, before anything starts
    print(f"run {run}: {scenario.name} seed {scenario.seed}, {scenario.obstacles.count} "
          f"obstacles, {scenario.timing.mode}{', secure' if secure else ''}")
    # `timeout`, CI runners: stop like Ctrl-C; the caller's handler comes back after
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        if args.view:
            return _up_with_view(args, scenario, run, secure, where)
        result = up(scenario, run, record=args.record, router=args.router,
                    log_dir=args.log_dir, log_level=args.process_log_level,
                    status=None if args.quiet else print, secure=secure, **where)
        return _finish(args, result, scenario)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _finish(args: argparse.Namespace, result: UpResult, scenario: Scenario) -> int:
    _report(result, scenario, args.plot)
    if args.record and result.outcome != "error":
        print(f"recorded to {args.record}")
    return OUTCOME_EXIT.get(result.outcome, result.exit_code)


def _up_with_view(args: argparse.Namespace, scenario: Scenario, run: str,
                  secure: Path | None, where: dict[str, Any]) -> int:
    """``up`` with the view process beside it, on a world_sim port chosen here."""
    from compose.run.launcher import free_port, up
    from compose.run.view_child import LINGER, finish_view, start_view

    if secure is not None or args.router:
        raise CosimError("--view works on the plain peer-to-peer run (no --secure, --router)")
    if args.view_rate <= 0:
        raise CosimError("--view-rate must be > 0")
    if importlib.util.find_spec("foxglove") is None:
        raise CosimError('--view needs foxglove-sdk: pip install -e ".[view]"')
    args.view_port = args.view_port or free_port()
    _check_port(args.view_port)
    logs = Path(args.log_dir or tempfile.mkdtemp(prefix=f"cosim-{run}-"))
    logs.mkdir(parents=True, exist_ok=True)
    port = free_port()
    view = start_view(scenario, run, port, args.view_port, args.view_rate, logs,
                      args.process_log_level)
    print(f"view: ws://127.0.0.1:{args.view_port} (Foxglove app: Open connection -> "
          f"Foxglove WebSocket; layout compose/foxglove/cosim-layout.json)", flush=True)
    try:
        result = up(scenario, run, record=args.record, log_dir=logs, port=port,
                    log_level=args.process_log_level, status=None if args.quiet else print,
                    **where)
        code = _finish(args, result, scenario)
        end = result.collector.truths[-1].t if result.collector.truths else 0.0
        print(f"view: showing the episode ({end:.1f} s at x{args.view_rate:g}), Ctrl-C to stop",
              flush=True)
        finish_view(view, result.outcome != "error", 60.0 + end / args.view_rate + LINGER)
    except BaseException:
        view.stop()
        raise
    return code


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


def _ros2(args: argparse.Namespace, secure: Path | None) -> dict[str, Any]:
    """``up``'s ``ros2`` (the bridge's arguments) and ``planner`` from --ros2, --commander."""
    if args.ros2 is None:
        if args.commander == "ros2":
            raise CosimError("--commander ros2 needs --ros2 [DOMAIN]: the bridge commands")
        return {}
    if secure is not None:
        raise CosimError("--ros2 works on runs without --secure (the bridge has no identity)")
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


def _check_port(port: int) -> None:
    """Refuse a --view-port that is taken, before anything starts."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError as exc:
            raise CosimError(f"--view-port {port}: {exc.strerror}") from None


def _interrupt(signum: int, _frame: FrameType | None) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _check_output(path: Path) -> None:
    """Refuse --record targets the recorder would refuse, before anything starts."""
    tlog = path.with_suffix(".tlog")
    for each in (path, tlog, *vehicle_paths(tlog).values()):
        if each.exists():
            raise CosimError(f"--record: {each} exists (remove it or record elsewhere)")
    if not path.parent.is_dir():
        raise CosimError(f"--record: folder {path.parent} does not exist")


def _secure_folder(args: argparse.Namespace) -> Path | None:
    if args.secure is None:
        return None
    if args.secure:
        return Path(args.secure)
    base = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix="cosim-certs-"))
    return base / "certs"


DEMO_SEED = 1
"""The demo's default episode: with the tracker, the paper's planner detours around the
obstacles and reaches the goal in 9.0 s, where the straight-line planner collides at 3.6 s
(both checked in-process, which lockstep equals bit for bit)."""
PICTURE = ("what {plot} shows: the UGV (green-edged dots) and the obstacles (small squares) "
           "once per frame, coloured by time (colour bar); dashed circles are where every "
           "obstacle was at the closest approach, the red line that gap; orange, the drone's "
           "Kalman tracks with 2-sigma ellipses; purple +, the planner's intermediate "
           "targets (its detours).")
ABOUT_SEED = ("seed 1: the paper's planner detours and reaches the goal; without avoidance "
              "(--set planner.name=straight) it collides at 3.6 s. With 5 obstacles and the "
              "tracker about one episode in eight collides (87.5 % of 200): --seed 2 shows one.")


def run_demo(args: argparse.Namespace) -> int:
    default = args.scenario is None and args.seed is None and not args.set
    if args.scenario is None:
        args.scenario = str(resources.files("compose") / "scenarios" / "paper.toml")
    if args.seed is None:
        args.seed = DEMO_SEED
    args.set = ['sensor.perception="tracker"', *args.set]  # the user's --set wins
    code = run_up(args)
    if code in OUTCOME_EXIT.values():
        print(PICTURE.format(plot=args.plot))
        if default:
            print(ABOUT_SEED)
    return ExitCode.SUCCESS if code in OUTCOME_EXIT.values() else code


def _report(result: UpResult, scenario: Scenario, plot: str | None) -> None:
    c = result.collector
    last = c.truths[-1] if c.truths else None
    when = f" at t={last.t:.1f}s tick {last.tick}" if last else ""
    print(f"outcome={result.outcome}{when} frames={len(c.truths)} plans={len(c.plans)} "
          f"tracks={len(c.tracks)} ({result.logs})")
    if plot and c.truths:
        from compose.record.plot import plot_recorded  # matplotlib only when drawing

        out = plot_recorded(Path(plot), scenario, c,
                            title=f"{scenario.name} seed {scenario.seed} (processes): "
                                  f"{result.outcome}{when}")
        print(f"plot written to {out}")
