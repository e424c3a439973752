"""Fixtures of the integration tests: real processes on one loopback Zenoh network.

Topology: the test's own Zenoh session listens on a free loopback port chosen at run
time, and every process (world_sim included) connects to it in peer mode with multicast
off and a loopback listen endpoint of its own, so gossip links the processes directly.
Every test gets its own ``--run``. Readiness is waited on with liveliness tokens
(``cosim/<run>/alive/**``, ``history=True``) or on data, always with a deadline; nothing
sleeps to synchronise. Each process runs as ``python -m <pkg>.process`` in a new session
(process group), logs to a file under ``tmp_path``, is stopped with SIGINT (SIGKILL after
a grace) and has its log printed when the test fails.

The suite runs with ``--import-mode=importlib``, so test modules cannot import this file:
the helpers are offered as fixtures (``cosim``, ``log_counts``).
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
import zenoh

from compose.run.launcher import Child
from compose.run.launcher import free_port as launcher_free_port
from compose.run.toml_out import scenario_to_toml
from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.keys import RunKeys
from protocol.mavlink import MavlinkParser, velocity_command_from
from protocol.messages import PlanState, TrackList, VelocityCommand, WorldTruth
from protocol.scenario import Scenario
from protocol.shell.session import LivelinessWatch, TransportOptions, zenoh_config

ROOT = Path(__file__).resolve().parents[2]
DEADLINE = 30.0
"""Default deadline (s) of every wait: generous, for a loaded 2-core machine."""
POLL = 0.02
"""Polling interval (s) of condition waits (not a synchronisation sleep)."""
TESTER = "tester"
"""Node name of the test's own liveliness token; world_sim waits for it before frame 0."""
_COUNTS = re.compile(r" counts (\{.*\})\s*$")


@pytest.fixture(scope="session", autouse=True)
def compiled_loops() -> None:
    """numba's loops compiled (or loaded) once, here, before any process starts: on an
    empty cache (a fresh checkout) every planner and observer a test starts would compile
    them itself, and a fleet's processes compiling at once on two cores can outlast a
    start deadline. The children load the cache this writes."""
    from uav_observer.kalman_kernel import compiled as tracker_loops
    from ugv_planner.sampling_kernel import compiled as sampling_loops

    sampling_loops()
    tracker_loops()


def read_counts(log: str) -> dict[str, int]:
    """The last ``counts {...}`` line a process logged at exit, as a dict ({} if none)."""
    for line in reversed(log.splitlines()):
        match = _COUNTS.search(line)
        if match:
            counts: dict[str, int] = ast.literal_eval(match.group(1))
            return counts
    return {}


class Node(Child):
    """One started process: the launcher's :class:`Child`, plus what tests read of it."""

    def counts(self) -> dict[str, int]:
        return read_counts(self.log())

    def check_running(self) -> None:
        assert self.running, (f"{self.name} exited with {self.popen.returncode}; log:\n"
                              f"{self.log()}")


def _wait(condition: Callable[[], bool], what: str, timeout: float,
          nodes: Sequence[Node]) -> None:
    """Poll ``condition`` until it holds; fail at the deadline or when a node dies."""
    deadline = time.monotonic() + timeout
    while not condition():
        for node in nodes:
            node.check_running()
        assert time.monotonic() < deadline, f"no {what} after {timeout:.0f} s"
        time.sleep(POLL)


class Liveliness:
    """Which ``cosim/<run>/alive/*`` tokens are alive: the processes' own
    :class:`~protocol.shell.session.LivelinessWatch`, with waits that fail when a node dies."""

    def __init__(self, session: zenoh.Session, keys: RunKeys) -> None:
        self.keys = keys
        self.watch = LivelinessWatch(session, keys.alive_all)  # closed with the session

    def alive_within(self, node: str, timeout: float) -> bool:
        """Wait up to ``timeout`` s for ``node``'s token; whether it is alive."""
        return self.watch.wait_for([self.keys.alive(node)], timeout)

    def is_alive(self, node: str) -> bool:
        return self.watch.is_alive(self.keys.alive(node))

    def wait_alive(self, names: Sequence[str], nodes: Sequence[Node] = (),
                   timeout: float = DEADLINE) -> None:
        _wait(lambda: all(self.is_alive(n) for n in names), f"liveliness of {list(names)}",
              timeout, nodes)

    def wait_gone(self, name: str, timeout: float = DEADLINE) -> None:
        _wait(lambda: not self.is_alive(name), f"liveliness DELETE of {name}", timeout, ())


class Tap:
    """Every sample published under ``cosim/<run>/**``, in arrival order (decoded lazily)."""

    def __init__(self, session: zenoh.Session, key_expr: str, keys: RunKeys) -> None:
        self.keys = keys
        self._samples: list[tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        item = (str(sample.key_expr), sample.payload.to_bytes())
        with self._lock:
            self._samples.append(item)

    def payloads(self, key: str) -> list[bytes]:
        with self._lock:
            return [p for k, p in self._samples if k == key]

    def keys_seen(self) -> set[str]:
        with self._lock:
            return {k for k, _ in self._samples}

    def truths(self) -> list[WorldTruth]:
        return [decode(p, WorldTruth) for p in self.payloads(self.keys.world_truth)]

    def plans(self) -> list[PlanState]:
        return [decode(p, PlanState) for p in self.payloads(self.keys.ugv_plan)]

    def tracks(self) -> list[TrackList]:
        return [decode(p, TrackList) for p in self.payloads(self.keys.uav_tracks)]

    def setpoints(self, dt: float) -> list[VelocityCommand]:
        """The SET_POSITION_TARGET_LOCAL_NED setpoints the planner sent, in order."""
        parser, out = MavlinkParser(), []
        for payload in self.payloads(self.keys.ugv_command):
            try:
                messages = parser.parse(payload)
            except ProtocolError as exc:
                raise AssertionError(f"unreadable command payload: {exc}") from None
            out += [velocity_command_from(m, dt) for m in messages
                    if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        return out

    def last_tick(self) -> int:
        """Tick of the newest truth seen (-1 before the first)."""
        payloads = self.payloads(self.keys.world_truth)
        return decode(payloads[-1], WorldTruth).tick if payloads else -1

    def wait_for(self, condition: Callable[[Tap], bool], what: str,
                 nodes: Sequence[Node] = (), timeout: float = DEADLINE) -> None:
        _wait(lambda: condition(self), what, timeout, nodes)


class Cosim:
    """Starts processes of one or more runs on the test's Zenoh network."""

    def __init__(self, session: zenoh.Session, endpoint: str, run: str, tmp_path: Path) -> None:
        self.session, self.endpoint, self.run, self.tmp_path = session, endpoint, run, tmp_path
        self.keys = RunKeys(run)
        self.nodes: list[Node] = []
        self._tokens: list[Any] = []

    def scenario_file(self, scenario: Scenario, name: str = "scenario") -> Path:
        path = self.tmp_path / f"{name}.toml"
        path.write_text(scenario_to_toml(scenario))
        return path

    def start(self, name: str, module: str, args: Sequence[str], run: str | None = None
              ) -> Node:
        """``python -m module --run <run> --connect <endpoint> ...`` in its own process group."""
        log_path = self.tmp_path / f"{name}.log"
        argv = [sys.executable, "-m", module, "--run", run or self.run,
                "--connect", self.endpoint, "--log-level", "INFO", *args]
        with log_path.open("wb") as log:
            popen = subprocess.Popen(argv, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=log,
                                     stderr=subprocess.STDOUT, start_new_session=True)
        node = Node(name, popen, log_path)
        self.nodes.append(node)
        return node

    def world(self, scenario_file: Path, run: str | None = None, name: str = "world_sim",
              wait_for: Sequence[str] = ("uav_observer", "ugv_planner", TESTER)) -> Node:
        return self.start(name, "world_sim.process",
                          ["--scenario", str(scenario_file), "--listen", "tcp/127.0.0.1:0",
                           "--wait-for", ",".join(wait_for)], run)

    def observer(self, scenario_file: Path | None = None, run: str | None = None,
                 name: str = "uav_observer") -> Node:
        args = ["--scenario", str(scenario_file)] if scenario_file else []
        return self.start(name, "uav_observer.process", args, run)

    def planner(self, scenario_file: Path | None = None, run: str | None = None,
                name: str = "ugv_planner") -> Node:
        args = ["--scenario", str(scenario_file)] if scenario_file else []
        return self.start(name, "ugv_planner.process", args, run)

    def liveliness(self, run: str | None = None) -> Liveliness:
        return Liveliness(self.session, RunKeys(run or self.run))

    def tap(self, run: str | None = None, key_expr: str | None = None) -> Tap:
        keys = RunKeys(run or self.run)
        return Tap(self.session, key_expr or keys.all, keys)

    def declare_tester(self, run: str | None = None) -> None:
        """Declare the test's token: world_sim (``--wait-for ...,tester``) starts frame 0."""
        keys = RunKeys(run or self.run)
        self._tokens.append(self.session.liveliness().declare_token(keys.alive(TESTER)))

    def mission(self, scenario: Scenario, run: str | None = None, prefix: str = ""
                ) -> tuple[Tap, Liveliness, dict[str, Node]]:
        """Start world_sim, uav_observer and ugv_planner of ``run`` and release frame 0.

        The tap subscribes before the test's token is declared, so it sees every frame.
        """
        run = run or self.run
        path = self.scenario_file(scenario, f"{prefix}scenario")
        tap, live = self.tap(run), self.liveliness(run)
        nodes = {"world_sim": self.world(path, run, name=f"{prefix}world_sim"),
                 "uav_observer": self.observer(None, run, name=f"{prefix}uav_observer"),
                 "ugv_planner": self.planner(None, run, name=f"{prefix}ugv_planner")}
        live.wait_alive(list(nodes), list(nodes.values()))
        self.declare_tester(run)
        return tap, live, nodes

    def close(self, failed: bool) -> None:
        for node in reversed(self.nodes):
            node.stop()
        for token in self._tokens:
            token.undeclare()
        if failed:
            for node in self.nodes:
                print(f"===== {node.name} (exit {node.popen.returncode}) {node.log_path}")
                print(node.log())


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]
                              ) -> Iterator[pytest.TestReport]:
    """Keep each phase's report on the item, so fixtures can tell a failed test."""
    report: pytest.TestReport = yield
    setattr(item, f"report_{report.when}", report)
    return report


def _failed(request: pytest.FixtureRequest) -> bool:
    return any(getattr(getattr(request.node, f"report_{when}", None), "failed", False)
               for when in ("setup", "call"))


@pytest.fixture
def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (chosen at run time)."""
    return launcher_free_port()


@pytest.fixture
def run_name() -> str:
    """A ``--run`` name no other test (or concurrent test session) uses."""
    return f"it-{os.getpid()}-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def zenoh_endpoint(free_port: int) -> str:
    return f"tcp/127.0.0.1:{free_port}"


@pytest.fixture
def zsession(zenoh_endpoint: str) -> Iterator[zenoh.Session]:
    """The test's Zenoh session: listens on the run-time port that every process joins."""
    with zenoh.open(zenoh_config(TransportOptions(listen=(zenoh_endpoint,)))) as session:
        yield session


@pytest.fixture
def cosim(request: pytest.FixtureRequest, zsession: zenoh.Session, zenoh_endpoint: str,
          run_name: str, tmp_path: Path) -> Iterator[Cosim]:
    """Start processes on the test network; all are stopped (and logs shown on failure)."""
    harness = Cosim(zsession, zenoh_endpoint, run_name, tmp_path)
    yield harness
    harness.close(_failed(request))


@pytest.fixture
def show_logs(request: pytest.FixtureRequest) -> Iterator[Callable[[Path], None]]:
    """Register a directory whose ``*.log`` files are printed if the test fails."""
    dirs: list[Path] = []
    yield dirs.append
    if _failed(request):
        for path in sorted(p for d in dirs for p in d.glob("*.log")):
            print(f"===== {path}")
            print(path.read_text(errors="replace"))


@pytest.fixture
def log_counts() -> Callable[[str], dict[str, int]]:
    """Parse the ``counts {...}`` line a process logs at exit."""
    return read_counts
