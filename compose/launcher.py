"""``cosim up``: start world_sim, uav_observer and ugv_planner as OS processes and run a mission.

The launcher picks a free loopback port, starts world_sim listening on it and the others
connecting to it (Zenoh peers on loopback, multicast off: no router to install), or,
with ``router=True``, a Zenoh router that every process joins as a client. It joins the
run itself to stream a one-line status per second and to collect the episode, waits for
world_sim's exit status (the outcome), then stops the rest with SIGINT.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from compose.collector import Collector
from compose.toml_out import scenario_to_toml
from protocol.errors import CosimError
from protocol.keys import RunKeys
from protocol.scenario import Scenario
from world_sim.process import EXIT as WORLD_OUTCOME_CODES

__all__ = ["Child", "UpResult", "free_port", "up"]

EXIT_CODES = WORLD_OUTCOME_CODES
"""Exit status by outcome: world_sim's, and so that of `cosim run` and `cosim up`."""
OUTCOMES = {code: outcome for outcome, code in EXIT_CODES.items()}
CHILD_DIED = 6
WORLD_EXIT_CODES = (0, 2, 3, 4, 5, 130)
"""world_sim's documented exit codes; any other (a crash) is reported as CHILD_DIED."""
ROUTER_START_TIMEOUT = 15.0
STOP_GRACE = 5.0


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Child:
    """One started process, its log file and how it ended."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path

    def tail(self, lines: int = 15) -> str:
        text = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(f"    {line}" for line in text[-lines:])

    def stop(self) -> int:
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(STOP_GRACE)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        return int(self.popen.returncode)


@dataclass
class UpResult:
    """What ``cosim up`` saw: the outcome, the exit code and the collected episode."""

    outcome: str
    exit_code: int
    collector: Collector
    log_dir: Path
    exit_codes: dict[str, int] = field(default_factory=dict)


def _wait_for_listener(child: Child, port: int, timeout: float) -> None:
    """Block until ``child`` accepts TCP on ``port``: Zenoh clients fail at once otherwise."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if child.popen.poll() is not None:
            raise CosimError(f"{child.name} exited with code {child.popen.returncode} before "
                             f"listening on port {port}:\n{child.tail()}")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    child.stop()
    raise CosimError(f"{child.name} did not listen on port {port} within {timeout:.0f} s")


def spawn(name: str, module: str, args: list[str], log_dir: Path) -> Child:
    log_path = log_dir / f"{name}.log"
    with log_path.open("wb") as log:
        popen = subprocess.Popen([sys.executable, "-m", module, *args], stdout=log,
                                 stderr=subprocess.STDOUT, start_new_session=True)
    return Child(name, popen, log_path)


def up(scenario: Scenario, run: str, record: str | None = None, router: bool = False,
       log_dir: str | Path | None = None, log_level: str = "INFO",
       status: Callable[[str], None] | None = print, start_timeout: float = 60.0) -> UpResult:
    """Run one mission as separate processes; ``status`` gets the per-second lines."""
    keys = RunKeys(run)
    logs = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix=f"cosim-{run}-"))
    logs.mkdir(parents=True, exist_ok=True)
    scenario_file = logs / "scenario.toml"
    scenario_file.write_text(scenario_to_toml(scenario))
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    common = ["--run", run, "--log-level", log_level]
    joins = ["--zenoh-mode", "client", "--connect", endpoint] if router else ["--connect", endpoint]
    children: list[Child] = []
    try:
        if router:
            children.append(spawn("router", "compose.router", ["--listen", endpoint], logs))
            _wait_for_listener(children[-1], port, ROUTER_START_TIMEOUT)
        waits = ["uav_observer", "ugv_planner", "launcher"] + (["recorder"] if record else [])
        world_join = joins if router else ["--listen", endpoint]
        children.append(spawn("world_sim", "world_sim.process",
                              ["--scenario", str(scenario_file), *common, *world_join,
                               "--wait-for", ",".join(waits),
                               "--start-timeout", str(start_timeout)], logs))
        for name, module in (("uav_observer", "uav_observer.process"),
                             ("ugv_planner", "ugv_planner.process")):
            children.append(spawn(name, module, [*common, *joins], logs))
        if record:
            children.append(spawn("recorder", "compose.recorder",
                                  [*common, *joins, "--out", record], logs))
        with Collector(keys, endpoint, scenario.waypoints, client=router) as collector:
            return _supervise(children, collector, logs, status)
    except BaseException:
        for child in reversed(children):
            child.stop()
        raise


def _supervise(children: list[Child], collector: Collector, logs: Path,
               status: Callable[[str], None] | None) -> UpResult:
    world = next(c for c in children if c.name == "world_sim")
    next_status = time.monotonic() + 1.0
    while world.popen.poll() is None:
        collector.pump(0.1)
        for child in children:
            code = child.popen.poll()
            if child is not world and code is not None and child.name != "recorder":
                return _abort(children, collector, logs, child, status)
        if status is not None and time.monotonic() >= next_status:
            next_status += 1.0
            status(collector.status_line())
    code = int(world.popen.returncode)
    collector.pump(0.3)
    codes = {c.name: c.stop() for c in reversed(children)}
    codes["world_sim"] = code
    outcome = OUTCOMES.get(code, "error")
    if outcome == "error":
        _warn(f"world_sim exited with code {code}; log tail ({world.log_path}):\n{world.tail()}")
    return UpResult(outcome, code if code in WORLD_EXIT_CODES else CHILD_DIED, collector, logs,
                    codes)


def _warn(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _abort(children: list[Child], collector: Collector, logs: Path, dead: Child,
           status: Callable[[str], None] | None) -> UpResult:
    code = dead.popen.returncode
    _warn(f"{dead.name} died with exit code {code}; log tail ({dead.log_path}):\n{dead.tail()}")
    codes = {c.name: c.stop() for c in reversed(children)}
    return UpResult("error", CHILD_DIED, collector, logs, codes)
