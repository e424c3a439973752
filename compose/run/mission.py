"""``cosim up`` as a typed call: one mission as separate processes, reported on stdout.

compose.cli.up turns the command line into an :class:`UpOptions` and a scenario; this
module checks what can be checked before anything starts (the --record target, the
--secure folder, the view's port), runs the launcher (compose.run.launcher.up), with the
view process beside it when asked, and prints the outcome line (and the picture).
"""

from __future__ import annotations

import importlib.util
import shutil
import signal
import socket
import sys
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Literal

from compose.record.tlog import vehicle_paths
from protocol.errors import OUTCOME_EXIT, CosimError, ExitCode

if TYPE_CHECKING:  # the launcher (Zenoh) loads when a mission starts
    from compose.run.launcher import UpResult
    from compose.run.local_sockets import SocketKind
    from protocol.scenario import Scenario

__all__ = ["UpOptions", "ViewOptions", "run_up"]


@dataclass(frozen=True, slots=True)
class ViewOptions:
    """``--view``: serve the run live to Foxglove."""

    port: int = 8765
    """The WebSocket port (0: any free one)."""
    rate: float = 1.0
    """Lockstep playback speed, as a multiple of simulated time."""
    wait: float = 60.0
    """Seconds a lockstep run's playback waits for a first client before it plays anyway."""


@dataclass(frozen=True, slots=True)
class UpOptions:
    """How ``cosim up`` runs a mission: transport, identity, outputs (the flags)."""

    run: str | None = None
    """Run name (key namespace cosim/<run>/); None: a random one."""
    record: Path | None = None
    router: bool = False
    secure: bool = False
    certs: Path | None = None
    """With ``secure``: a ``cosim certs`` folder; None: new ones in the log folder."""
    log_dir: Path | None = None
    """Where the logs go; None: a temporary folder, removed after a clean run."""
    log_level: str = "INFO"
    lowlatency: bool | None = None
    cpu: int | None | Literal["auto"] = "auto"
    sockets: SocketKind = "auto"
    """Unix domain sockets or loopback TCP between the processes (compose.run.local_sockets)."""
    quiet: bool = False
    view: ViewOptions | None = None
    plot: Path | None = None
    ros2: tuple[str, ...] | None = None
    """The ROS 2 bridge's arguments (``cosim-ros2``); None: no bridge."""
    planner: bool = True
    """False when another commander (the ROS 2 bridge) drives the rover."""


def run_up(scenario: Scenario, options: UpOptions) -> int:
    """Run the mission; the exit status (the outcome's, or why it did not run)."""
    from compose.run.launcher import check_certs, up
    from protocol.keys import RunKeys

    run = options.run or f"run-{uuid.uuid4().hex[:8]}"
    RunKeys(run)  # a bad name fails here, before anything starts
    if options.record is not None:
        _check_output(options.record)
    if options.certs is not None:
        check_certs(options.certs, options.router)
    print(f"run {run}: {scenario.name} seed {scenario.seed}, {scenario.obstacles.count} "
          f"obstacles, {scenario.timing.mode}{', secure' if options.secure else ''}")
    # `timeout`, CI runners: stop like Ctrl-C; the caller's handler comes back after
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        if options.view is not None:
            return _up_with_view(scenario, run, options, options.view)
        result = up(scenario, run, record=_text(options.record), router=options.router,
                    log_dir=options.log_dir, log_level=options.log_level,
                    status=None if options.quiet else print, secure=options.certs,
                    new_certs=options.secure and options.certs is None,
                    lowlatency=options.lowlatency, cpu=options.cpu, sockets=options.sockets,
                    ros2=None if options.ros2 is None else list(options.ros2),
                    planner=options.planner)
        return _finish(options, result, scenario)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _text(path: Path | None) -> str | None:
    return None if path is None else str(path)


def _finish(options: UpOptions, result: UpResult, scenario: Scenario) -> int:
    _report(result, scenario, options.plot)
    if options.record is not None and result.outcome != "error":
        print(f"recorded to {options.record}")
    return OUTCOME_EXIT.get(result.outcome, result.exit_code)


def _up_with_view(scenario: Scenario, run: str, options: UpOptions, view: ViewOptions) -> int:
    """``up`` with the view process beside it, on a world_sim port chosen here."""
    from compose.run.launcher import free_port, up
    from compose.run.view_child import finish_view, start_view, view_timeout

    if options.secure or options.router:
        raise CosimError("--view works on the plain peer-to-peer run (no --secure, --router)")
    if view.rate <= 0:
        raise CosimError(f"--view-rate {view.rate:g}: must be > 0")
    if view.wait < 0:
        raise CosimError(f"--view-wait {view.wait:g}: must be >= 0 s")
    if importlib.util.find_spec("foxglove") is None:
        raise CosimError('--view needs foxglove-sdk: pip install -e ".[view]"')
    view_port = view.port or free_port()
    _check_port(view_port)
    temporary = options.log_dir is None
    logs = options.log_dir or Path(tempfile.mkdtemp(prefix=f"cosim-{run}-"))
    logs.mkdir(parents=True, exist_ok=True)
    port = free_port()
    child = start_view(scenario, run, port, view_port, view.rate, view.wait, logs,
                       options.log_level)
    print(f"view: ws://127.0.0.1:{view_port} (Foxglove app: Open connection -> "
          f"Foxglove WebSocket; layout compose/foxglove/cosim-layout.json)", flush=True)
    if scenario.timing.mode == "lockstep":
        print(f"view: plays the episode from the first client's subscription, or after "
              f"{view.wait:g} s without one (--view-wait S to change it; Ctrl-C stops)",
              flush=True)
    try:
        result = up(scenario, run, record=_text(options.record), log_dir=logs, port=port,
                    log_level=options.log_level, status=None if options.quiet else print,
                    lowlatency=options.lowlatency, cpu=options.cpu, sockets=options.sockets,
                    ros2=None if options.ros2 is None else list(options.ros2),
                    planner=options.planner, also_wait=("view",))
        clean = result.outcome in OUTCOME_EXIT
        result.logs_kept = not (temporary and clean)
        code = _finish(options, result, scenario)
        end = result.collector.truths[-1].t if result.collector.truths else 0.0
        timeout = view_timeout(view.wait, end, view.rate)
        print(f"view: showing the episode ({end:.1f} s at x{view.rate:g}; at most "
              f"{timeout:.0f} s more), Ctrl-C to stop", flush=True)
        status = finish_view(child, clean, timeout)
    except BaseException:
        child.stop()
        raise
    _tidy_view(logs, temporary and clean, status)
    return code


def _tidy_view(logs: Path, remove: bool, status: int) -> None:
    """Remove a clean run's temporary logs once the view has ended well too."""
    if not remove:
        return
    if status in (ExitCode.SUCCESS, ExitCode.STOPPED):
        shutil.rmtree(logs, ignore_errors=True)
    else:
        print(f"view exited with status {status}; logs kept in {logs}", file=sys.stderr)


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


def _report(result: UpResult, scenario: Scenario, plot: Path | None) -> None:
    c = result.collector
    last = c.truths[-1] if c.truths else None
    when = f" at t={last.t:.1f}s tick {last.tick}" if last else ""
    print(f"outcome={result.outcome}{when} frames={len(c.truths)} plans={len(c.plans)} "
          f"tracks={len(c.tracks)} ({result.logs})")
    if plot is not None and c.truths:
        from compose.record.plot import plot_recorded  # matplotlib only when drawing

        out = plot_recorded(plot, scenario, c,
                            title=f"{scenario.name} seed {scenario.seed} (processes): "
                                  f"{result.outcome}{when}")
        print(f"plot written to {out}")
