"""``cosim up``: start world_sim, uav_observer and ugv_planner as OS processes and run a mission.

The launcher picks a free loopback port, starts world_sim listening on it and the others
connecting to it (Zenoh peers on this host, multicast off: no router to install; between
themselves over Unix domain sockets unless TLS is on, compose.run.local_sockets), or,
with ``router=True``, a Zenoh router that every process joins as a client. It joins the
run itself to stream a one-line status per second and to collect the episode, waits for
world_sim's exit status (the outcome), then stops the rest with SIGINT. Every child is
watched (the recorder too: its death is exit 6, a recording that missed frames exit 7)
and dies with the launcher (protocol.shell.process.die_with_parent), so no run outlives it.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from compose.run.collector import Collector
from compose.run.local_sockets import SocketDir, SocketKind, unix_sockets
from compose.run.ports import PortTaken, free_port, lost_port, retry_port_taken
from compose.run.toml_out import scenario_to_toml
from protocol.errors import OUTCOME_EXIT, CosimError, ExitCode
from protocol.keys import RunKeys
from protocol.scenario import Scenario
from protocol.shell.certs import make_certs
from protocol.shell.process import PARENT_ENV
from protocol.shell.signing_key import new_key_file
from protocol.shell.world_end import FINAL_EVENTS

__all__ = ["Child", "LOWLATENCY_MAX_OBSTACLES", "UpResult", "check_certs", "free_port",
           "lowlatency_for", "stack_cpu", "up", "wait_for_listener"]

EXIT_CODES = OUTCOME_EXIT
"""Exit status by outcome: world_sim's, and so that of `cosim run` and `cosim up`."""
OUTCOMES: dict[int, str] = {code: outcome for outcome, code in EXIT_CODES.items()}
WORLD_EXIT_CODES = frozenset({*OUTCOME_EXIT.values(), ExitCode.BAD_INPUT,
                              ExitCode.PEER_UNAVAILABLE, ExitCode.STOPPED})
"""world_sim's documented exit codes; any other (a crash) is reported as CHILD_DIED."""
COUNTED = frozenset({"world_sim", "uav_observer", "ugv_observer", "ugv_planner"})
"""The children that log a ``counts {...}`` line when they end."""
_COUNTS = re.compile(r" counts \{.*\}\s*$")
ROUTER_START_TIMEOUT = 15.0
STOP_GRACE = 5.0
LOWLATENCY_MAX_OBSTACLES = 100
"""Worlds up to this many obstacles run on Zenoh's lowlatency transport: their largest
payload, a frame's track list, is about 27 KB at 100 (267 bytes a track), inside what a
lowlatency link carries (protocol.shell.session.LOWLATENCY_PAYLOAD_MAX); bigger worlds take
the default transport, which fragments."""
MAVLINK_KEY = "mavlink.key"
"""The run's MAVLink signing key, in its log folder while it runs."""


def lowlatency_for(scenario: Scenario, router: bool = False) -> bool:
    """Whether ``up`` puts a run on the lowlatency transport by default: peers only (no
    router) and at most LOWLATENCY_MAX_OBSTACLES obstacles."""
    return not router and scenario.obstacles.count <= LOWLATENCY_MAX_OBSTACLES


@dataclass
class Child:
    """One started process (its own process group), its log file and how it ended."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path

    @property
    def running(self) -> bool:
        return self.popen.poll() is None

    def signal(self, sig: signal.Signals) -> None:
        """Send ``sig`` to the whole process group while it runs."""
        if self.running:
            os.killpg(self.popen.pid, sig)

    def kill(self) -> int:
        """SIGKILL the process group and reap it."""
        self.signal(signal.SIGKILL)
        return int(self.popen.wait())

    def stop(self, grace: float = STOP_GRACE, signalled: bool = False) -> int:
        """SIGINT the process group (SIGCONT first: a stopped process cannot handle it;
        no second SIGINT when ``signalled``), SIGKILL after ``grace`` s; the exit status."""
        if self.running:
            self.signal(signal.SIGCONT)
            if not signalled:
                self.signal(signal.SIGINT)
            try:
                self.popen.wait(grace)
            except subprocess.TimeoutExpired:
                self.kill()
        return int(self.popen.returncode)

    def counted(self) -> bool:
        """Whether the process logged its final ``counts {...}`` line."""
        return any(_COUNTS.search(line) for line in self.log().splitlines()[-50:])

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def tail(self, lines: int = 15) -> str:
        return "\n".join(f"    {line}" for line in self.log().splitlines()[-lines:])


@dataclass
class UpResult:
    """What ``cosim up`` saw: the outcome, the exit code and the collected episode."""

    outcome: str
    exit_code: int
    collector: Collector
    log_dir: Path
    exit_codes: dict[str, int] = field(default_factory=dict)
    logs_kept: bool = True
    """False when ``up`` made ``log_dir`` itself and removed it after a clean run."""

    @property
    def logs(self) -> str:
        """Where the processes' logs are, for a report line (not a removed folder)."""
        if self.logs_kept:
            return f"logs in {self.log_dir}"
        return "logs removed after a clean run; cosim up --log-dir keeps them"


def wait_for_listener(child: Child, port: int, timeout: float) -> None:
    """Block until ``child`` accepts TCP on ``port``: Zenoh clients fail at once otherwise."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if lost_port(child.popen, child.log):
            raise PortTaken(f"{child.name}: {_last_line(child)}")
        if child.popen.poll() is not None:
            raise CosimError(f"{child.name} exited with code {child.popen.returncode} before "
                             f"listening on port {port}:\n{child.tail()}")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    child.stop()
    raise CosimError(f"{child.name} did not listen on port {port} within {timeout:.0f} s")


def spawn(name: str, module: str, args: list[str], log_dir: Path,
          cpu: int | None = None) -> Child:
    """Start ``python -m module`` in its own process group, dying with this process;
    with ``cpu``, on that CPU only (set before the interpreter has started a thread, so
    Zenoh's threads inherit it)."""
    log_path = log_dir / f"{name}.log"
    env = {**os.environ, PARENT_ENV: str(os.getpid())}  # see protocol.shell.process.die_with_parent
    with log_path.open("wb") as log:
        popen = subprocess.Popen([sys.executable, "-m", module, *args], stdout=log,
                                 stderr=subprocess.STDOUT, start_new_session=True, env=env)
    if cpu is not None:
        os.sched_setaffinity(popen.pid, {cpu})
    return Child(name, popen, log_path)


def stack_cpu(scenario: Scenario) -> int | None:
    """The CPU ``up`` runs world_sim, uav_observer and ugv_planner on by default: in
    lockstep, on a host where this process may use two CPUs or more, the first of them;
    else None (where the scheduler likes).

    A lockstep frame passes through the three processes one after another, so they never
    need two CPUs at once, and a process waking another on the same CPU is much cheaper
    than across CPUs (docs/performance.md: on 2 vCPUs it raised the lockstep frame rate
    at 10 obstacles by about a fifth and cut the round trip's median by a third). The
    launcher's own session and a recorder stay unpinned."""
    allowed = sorted(os.sched_getaffinity(0))
    if scenario.timing.mode != "lockstep" or len(allowed) < 2:
        return None
    return allowed[0]


def stop_all(children: list[Child]) -> dict[str, int]:
    """SIGINT every child once, all at once, then reap each (SIGKILL after STOP_GRACE);
    a child that ended without its counts line is reported (it lost its counts).

    One SIGINT only: a second one, while a process is already shutting down, gains
    nothing and used to arrive as it wrote its counts."""
    for child in children:
        child.signal(signal.SIGCONT)
        child.signal(signal.SIGINT)
    codes = {c.name: c.stop(signalled=True) for c in reversed(children)}
    for child in children:
        if child.name in COUNTED and not child.counted():
            _warn(f"{child.name} ended (exit {codes[child.name]}) without its counts line; "
                  f"log tail ({child.log_path}):\n{child.tail(5)}")
    return codes


@retry_port_taken
def up(scenario: Scenario, run: str, record: str | None = None, router: bool = False,
       log_dir: str | Path | None = None, log_level: str = "INFO",
       status: Callable[[str], None] | None = print, start_timeout: float = 60.0,
       secure: str | Path | None = None, port: int | None = None,
       lowlatency: bool | None = None, cpu: int | None | Literal["auto"] = "auto",
       new_certs: bool = False, ros2: list[str] | None = None,
       planner: bool = True, sign: bool = True,
       also_wait: tuple[str, ...] = (), sockets: SocketKind = "auto") -> UpResult:
    """Run one mission as separate processes; ``status`` gets the per-second lines.

    Without ``log_dir`` the logs go to a new ``cosim-<run>-*`` folder in the temporary
    directory, removed after a run whose processes all ended cleanly and kept (its path
    on stderr) when one failed.

    ``secure`` is a folder of certificates (``cosim certs``; refused when it holds no
    CA), or with ``new_certs`` they are made for this run in the log folder's
    ``certs/``, and their private keys removed when the run ends: every link is then TLS
    with mutual authentication and every process enforces the run's ACL
    (protocol.shell.session.access_control).

    The planner signs its MAVLink setpoints and commands with a key made for this run
    (``mavlink.key`` in the log folder, mode 0600, removed when the run ends; its path,
    never the key, on the command lines) and world_sim obeys only frames signed with it,
    so copying the planner's MAVLink ids does nothing even on an unsecured network.
    A run commanded by the ROS 2 bridge (``planner=False``) gives the key to the bridge
    instead; ``sign=False`` runs unsigned.

    ``lowlatency`` puts every process of the run, and the launcher's own session, on
    Zenoh's lowlatency transport; None (the default) does so for worlds of up to
    LOWLATENCY_MAX_OBSTACLES obstacles without a router.

    ``cpu`` is the CPU world_sim, uav_observer and ugv_planner run on: "auto" (the
    default) is :func:`stack_cpu`'s choice, None leaves them to the scheduler.

    ``sockets`` is how the processes it starts reach each other: "unix" (Unix domain
    sockets in a fresh folder, removed after the run; world_sim listens on its TCP port
    too), "tcp" (loopback TCP), or "auto" (the default: unix for a peer run without TLS,
    compose.run.local_sockets).

    ``ros2`` starts the ROS 2 bridge (``cosim-ros2``) with these extra arguments, and
    frame 0 waits for it; ``planner=False`` starts no ugv_planner (the bridge, started
    with ``--command``, is then the UGV's commander). ``also_wait`` names processes started
    beside the run whose liveliness token frame 0 waits for too (``cosim up --view``'s
    view, so a fast lockstep episode cannot end before the view has subscribed).

    Without ``port`` one is chosen free, and chosen again when another process takes it
    before the run's listener binds it (compose.run.ports).
    """
    keys = RunKeys(run)
    try:  # before anything is made: a refused choice leaves no folder and no key behind
        unix = unix_sockets(sockets, secure is not None or new_certs, router)
    except ValueError as exc:
        raise CosimError(f"up: {exc}") from None
    logs = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix=f"cosim-{run}-"))
    logs.mkdir(parents=True, exist_ok=True)
    scenario_file = logs / "scenario.toml"
    scenario_file.write_text(scenario_to_toml(scenario))
    if new_certs and secure is not None:
        raise CosimError("up: secure (a certificates folder) or new_certs, not both")
    certs = None if secure is None else check_certs(Path(secure), router)
    if new_certs:
        certs = logs / "certs"
        make_certs(certs, router=router)
    chosen = port is None
    port = port or free_port()
    endpoint = f"{'tls' if certs is not None else 'tcp'}/127.0.0.1:{port}"
    common = ["--run", run, "--log-level", log_level]
    commander = "ugv_planner" if planner else "ros2_bridge"
    if not planner:  # the bridge's ACL right and lockstep pacing (protocol.shell.process)
        common += ["--commander", commander]
    if certs is not None:
        common += ["--secure", str(certs)]
    if lowlatency is None:
        lowlatency = lowlatency_for(scenario, router)
    if cpu == "auto":
        cpu = stack_cpu(scenario)
    if lowlatency:
        common.append("--zenoh-lowlatency")
    joins = ["--zenoh-mode", "client", "--connect", endpoint] if router else ["--connect", endpoint]

    def join(name: str) -> list[str]:
        """How process ``name`` joins the run."""
        if local is None:
            return joins
        return ["--connect", local.endpoint("world_sim"), "--listen", local.endpoint(name)]

    signed = sign
    signing = ["--mavlink-key", str(new_key_file(logs / MAVLINK_KEY))] if signed else []
    children: list[Child] = []
    local: SocketDir | None = None
    try:
        local = SocketDir(run) if unix else None
        if router:
            children.append(spawn("router", "compose.run.router",
                                  ["--listen", endpoint, "--log-level", log_level,
                                   *(["--secure", str(certs)] if certs else []),
                                   "--commander", commander], logs))
            wait_for_listener(children[-1], port, ROUTER_START_TIMEOUT)
        # the robot's own perception (onboard.platforms): a second observer process
        robot = ["ugv_observer"] if scenario.onboard.platforms != "drone" else []
        waits = ["uav_observer", *robot, "ugv_planner", "launcher"] + (
            ["recorder"] if record else [])
        waits = [w for w in waits if planner or w != "ugv_planner"]
        waits += ["ros2_bridge"] if ros2 is not None else []
        waits += also_wait  # processes started beside the run (the live view)
        world_join = joins if router else ["--listen", endpoint, *(
            [] if local is None else ["--listen", local.endpoint("world_sim")])]
        children.append(spawn("world_sim", "world_sim.process",
                              ["--scenario", str(scenario_file), *common, *world_join,
                               *signing, "--wait-for", ",".join(waits),
                               "--start-timeout", str(start_timeout)], logs, cpu))
        for name, module in (("uav_observer", "uav_observer.process"),
                             *(("ugv_observer", "uav_observer.process") for _ in robot),
                             ("ugv_planner", "ugv_planner.process")):
            if planner or name != "ugv_planner":
                extra = {"ugv_planner": signing, "ugv_observer": ["--platform", "ugv"]}
                children.append(spawn(name, module, [*common, *join(name), *extra.get(name, [])],
                                      logs, cpu))
        if ros2 is not None:
            children.append(spawn("ros2_bridge", "ros2_bridge.process",
                                  [*common, *join("ros2_bridge"), *ros2,
                                   *([] if planner else signing)],
                                  logs))
        if record:
            children.append(spawn("recorder", "compose.record.recorder",
                                  [*common, *join("recorder"), "--out", record,
                                   "--from-frame-0"], logs))
        with Collector(keys, endpoint if local is None else local.endpoint("world_sim"),
                       scenario.waypoints, client=router,
                       listen=None if local is None else local.endpoint("launcher"),
                       secure=None if certs is None else str(certs),
                       lowlatency=lowlatency, commander=commander,
                       peers=("world_sim", *(w for w in waits
                                             if w not in ("launcher", "recorder", *also_wait)))
                       ) as collector:
            result = _supervise(children, collector, logs, status)
        if lost_port(children[0].popen, children[0].log):
            raise PortTaken(f"{children[0].name}: {_last_line(children[0])}")
    except BaseException as exc:
        stop_all(children)
        if isinstance(exc, CosimError) and children and lost_port(children[0].popen,
                                                                  children[0].log):
            # the listener found its port taken (the collector may have met the taker)
            if log_dir is None:
                shutil.rmtree(logs, ignore_errors=True)
            why = f"{children[0].name}: {_last_line(children[0])}"
            raise (PortTaken(why) if chosen else CosimError(why)) from None
        raise
    finally:
        (logs / MAVLINK_KEY).unlink(missing_ok=True)
        if local is not None:
            local.remove()
        if new_certs and certs is not None:
            _remove_keys(certs)
    if log_dir is None:
        _tidy(result)
    return result


def _tidy(result: UpResult) -> None:
    """Remove the temporary log folder of a clean run; say where a failed run's logs are."""
    if result.outcome in OUTCOME_EXIT:
        shutil.rmtree(result.log_dir, ignore_errors=True)
        result.logs_kept = False
    else:
        _warn(f"logs kept in {result.log_dir}")


def check_certs(folder: Path, router: bool = False) -> Path:
    """``folder`` if it is a ``cosim certs`` output (it holds the CA, and the router's
    certificate for a run with a router); else one line saying how to make one. A missing
    or unrelated folder is never filled silently."""
    if not folder.is_dir():
        raise CosimError(f"--secure {folder}: no such folder; make the certificates with "
                         f"`cosim certs {folder}`")
    if not (folder / "ca.pem").is_file():
        raise CosimError(f"--secure {folder}: not a `cosim certs` folder (no ca.pem); make "
                         f"the certificates with `cosim certs {folder}`")
    if router and not (folder / "router.pem").is_file():
        raise CosimError(f"--secure {folder}: router.pem is missing for --router (make the "
                         f"files with `cosim certs {folder} --router`)")
    return folder


def _remove_keys(folder: Path) -> None:
    """The private keys of a run's own certificates go with the run."""
    for key in folder.glob("*.key"):
        key.unlink(missing_ok=True)


def _supervise(children: list[Child], collector: Collector, logs: Path,
               status: Callable[[str], None] | None) -> UpResult:
    world = next(c for c in children if c.name == "world_sim")
    next_status = time.monotonic() + 1.0
    ended: set[str] = set()
    while world.popen.poll() is None:
        collector.pump(0.1)
        for child in children:
            code = child.popen.poll()
            if child is world or code is None or child.name in ended:
                continue
            if not _ended_with_episode(child, code, collector):
                return _abort(children, collector, logs, child, status)
            ended.add(child.name)
        if status is not None and time.monotonic() >= next_status:
            next_status += 1.0
            status(collector.status_line())
    code = int(world.popen.returncode)
    collector.pump(0.3)
    codes = stop_all(children)
    codes["world_sim"] = code
    outcome = OUTCOMES.get(code, "error")
    if outcome == "error":
        _warn(f"world_sim exited with code {code}; log tail ({world.log_path}):\n{world.tail()}")
    exit_code = code if code in WORLD_EXIT_CODES else ExitCode.CHILD_DIED
    recorder = next((c for c in children if c.name == "recorder"), None)
    if recorder is not None and codes["recorder"] != 0:
        _warn(f"recorder: {_last_line(recorder)}")
        died = (ExitCode.RECORDING_INCOMPLETE
                if codes["recorder"] == ExitCode.RECORDING_INCOMPLETE else ExitCode.CHILD_DIED)
        return UpResult("error", died, collector, logs, codes)
    return UpResult(outcome, exit_code, collector, logs, codes)


FOLLOWERS = frozenset({"uav_observer", "ugv_observer", "ugv_planner"})
"""The processes that end by themselves with world_sim's episode (protocol.shell.world_end)."""


def _ended_with_episode(child: Child, code: int, collector: Collector) -> bool:
    """Whether ``child`` exited with the episode's status after world_sim's final event
    (before world_sim's own exit was seen): it ended with the episode, it did not die."""
    if child.name not in FOLLOWERS or code not in OUTCOME_EXIT.values():
        return False
    collector.pump(0.1)  # the final event reached the child: it is on its way here too
    return any(event.kind in FINAL_EVENTS for event in collector.events)


def _last_line(child: Child) -> str:
    lines = child.log().splitlines()
    errors = [line for line in lines if " ERROR " in line]
    return (errors or lines or [f"exited with code {child.popen.returncode}"])[-1]


def _warn(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _abort(children: list[Child], collector: Collector, logs: Path, dead: Child,
           status: Callable[[str], None] | None) -> UpResult:
    code = dead.popen.returncode
    _warn(f"{dead.name} died with exit code {code}; log tail ({dead.log_path}):\n{dead.tail()}")
    codes = stop_all(children)
    return UpResult("error", ExitCode.CHILD_DIED, collector, logs, codes)
