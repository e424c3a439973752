"""``cosim up`` of a fleet: world_sim, one planner per UGV, one observer per drone, the fusers.

Every vehicle is its own process over real Zenoh, in lockstep (world_sim.shell.fleet_node):
``ugv-planner --vehicle ID`` per UGV, ``uav-observer --vehicle ID`` per drone, and
``uav-observer --platform ugv --vehicle ID`` per UGV served by several drones (it fuses
their lists for that UGV's planner), plus the recorder with ``record``. The launcher's
own session streams a status line per second and collects each vehicle's final event
(``world/events/<id>``); when world_sim exits every process is stopped, each one's log
(``<name>.log`` in the log folder) must end with its counts line, and the outcome is
printed per vehicle and for the fleet (compose.run.fleet_report.outcome_lines).

Across hosts every process joins one Zenoh router as a client: ``router=True`` starts
it here (compose.run.router), ``connect`` names one already running, and ``only``
starts just some of the fleet's parts on this host (protocol.fleet_processes.
select_processes), the rest running on the others against the same router. The host
with world_sim waits, as on one host, for every process of the fleet wherever it runs.
"""

from __future__ import annotations

import re
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from compose.run.fleet_report import VehicleEnd, outcome_lines
from compose.run.launcher import (
    Child,
    check_certs,
    free_port,
    spawn,
    stop_all,
    wait_for_listener,
)
from compose.run.toml_out import scenario_to_toml
from protocol.codec import decode
from protocol.errors import OUTCOME_EXIT, CosimError, ExitCode, ProtocolError
from protocol.fleet import serving, uav_ids, ugv_ids
from protocol.fleet_processes import node_name, select_processes, vehicle_processes
from protocol.keys import RunKeys
from protocol.messages import EventKind, WorldEvent, WorldTruth
from protocol.scenario import Scenario
from protocol.shell.certs import LEAVES, make_certs
from protocol.shell.session import LivelinessWatch, TransportOptions, open_session

__all__ = ["FleetUpResult", "fleet_certs", "fleet_children", "report", "up_fleet"]

OUTCOMES = {int(code): outcome for outcome, code in OUTCOME_EXIT.items()}
_DIGEST = re.compile(r"fleet digest ([0-9a-f]{64})")
_ENDS = {EventKind.GOAL_REACHED: "success", EventKind.COLLISION: "collision",
         EventKind.TIMEOUT: "timeout"}


@dataclass
class FleetUpResult:
    """What ``up_fleet`` saw: the outcome, the exit code, each UGV's end, the digest."""

    outcome: str
    exit_code: int
    log_dir: Path
    ends: list[VehicleEnd] = field(default_factory=list)
    digest: str = ""
    """world_sim's fleet trajectory digest (world_sim.fleet_world.FleetDigest)."""
    exit_codes: dict[str, int] = field(default_factory=dict)


def fleet_children(scenario: Scenario) -> list[tuple[str, str, list[str]]]:
    """(process name, module, its own arguments) of every vehicle's process."""
    out = [(node_name("ugv_planner", u), "ugv_planner.process", ["--vehicle", u])
           for u in ugv_ids(scenario)]
    out += [(node_name("uav_observer", d), "uav_observer.process", ["--vehicle", d])
            for d in uav_ids(scenario)]
    out += [(node_name("ugv_observer", u), "uav_observer.process",
             ["--platform", "ugv", "--vehicle", u])
            for u, s in zip(ugv_ids(scenario), serving(scenario), strict=True) if len(s) > 1]
    return out


class _Watch:
    """The launcher's session: the newest frame, and every vehicle's events."""

    def __init__(self, keys: RunKeys, endpoint: str, lowlatency: bool,
                 certs: Path | None = None, client: bool = False) -> None:
        self.keys = keys
        self.tick, self.t = -1, 0.0
        self.events: list[tuple[str, WorldEvent]] = []
        self._lock = threading.Lock()
        scheme = endpoint.split("/", 1)[0]
        self.transport = TransportOptions(mode="client" if client else "peer",
                                           listen=() if client else (f"{scheme}/127.0.0.1:0",),
                                           connect=(endpoint,), identity="launcher",
                                           lowlatency=lowlatency,
                                           secure=None if certs is None else str(certs))

    def __enter__(self) -> _Watch:
        self._stack = ExitStack()
        session = self._stack.enter_context(open_session(self.transport))
        self.session = session
        k = self.keys
        self._stack.enter_context(session.declare_subscriber(k.world_truth, self._on_truth))
        self._stack.enter_context(session.declare_subscriber(k.fleet_events, self._on_event))
        self.live = self._stack.enter_context(LivelinessWatch(session, k.alive_all))
        return self

    def __exit__(self, *exc: object) -> None:
        self._stack.close()

    def declare_when_linked(self, peers: list[str]) -> None:
        """The launcher's token (world_sim waits for it) once every peer's is seen: a
        seen token means a link, so no frame is missed."""
        if not getattr(self, "_token", False) and self.live.wait_for(peers, 0.0):
            self._stack.enter_context(self.session.liveliness().declare_token(
                self.keys.alive("launcher")))
            self._token = True

    def _on_truth(self, sample: zenoh.Sample) -> None:
        try:
            truth = decode(sample.payload.to_bytes(), WorldTruth)
        except ProtocolError:
            return
        with self._lock:
            self.tick, self.t = max(self.tick, truth.tick), max(self.t, truth.t)

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            event = decode(sample.payload.to_bytes(), WorldEvent)
        except ProtocolError:
            return
        with self._lock:
            self.events.append((str(sample.key_expr).rsplit("/", 1)[-1], event))

    def ends(self, scenario: Scenario) -> list[VehicleEnd]:
        """Each UGV's end, from its final event ('running' while it has none)."""
        count = scenario.obstacles.count
        with self._lock:
            final = {v: e for v, e in self.events if e.kind in _ENDS}
        out = []
        for u in ugv_ids(scenario):
            e = final.get(u)
            hit = ("" if e is None or e.kind != EventKind.COLLISION else "terrain"
                   if e.terrain_id else "robot" if e.obstacle_id >= count else "obstacle")
            out.append(VehicleEnd(u, "running" if e is None else _ENDS[e.kind],
                                  float("nan") if e is None else e.t, hit))
        return out

    def status(self, scenario: Scenario) -> str:
        ends = self.ends(scenario)
        done = sum(e.outcome != "running" for e in ends)
        return (f"tick={self.tick} t={self.t:.1f}s ended={done}/{len(ends)} "
                f"reached={sum(e.outcome == 'success' for e in ends)}")


def up_fleet(scenario: Scenario, run: str, log_dir: str | Path | None = None,
             log_level: str = "INFO", status: Callable[[str], None] | None = print,
             start_timeout: float = 60.0, record: str | None = None,
             secure: str | Path | None = None, new_certs: bool = False,
             port: int | None = None, router: bool = False, connect: str | None = None,
             only: Sequence[str] | None = None) -> FleetUpResult:
    """Run one fleet episode as separate processes; ``status`` gets the per-second lines.
    Without ``log_dir`` the logs go to a new temporary folder, kept (and named in the
    result) whatever the outcome.

    ``secure`` is a ``cosim certs`` folder holding a certificate for every vehicle's
    process too (protocol.fleet_processes.vehicle_processes), or with ``new_certs`` they are made
    in the log folder's ``certs/`` and their private keys removed when the run ends:
    every link is then TLS with mutual authentication, and each vehicle's process may
    put only its own vehicle's keys (protocol.shell.session.access_control).

    ``router`` starts a Zenoh router on the run's endpoint and every process joins it
    as a client; ``connect`` joins a router already running there instead (another
    host's), with ``only`` the fleet parts to start here (all of them by default). A
    host without world_sim runs until world_sim's token, once seen, is gone."""
    keys = RunKeys(run)
    logs = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix=f"cosim-{run}-"))
    logs.mkdir(parents=True, exist_ok=True)
    scenario_file = logs / "scenario.toml"
    scenario_file.write_text(scenario_to_toml(scenario))
    chosen = select_processes(scenario, only or ["world", "drones", "ugvs"])
    certs = fleet_certs(scenario, logs, secure, new_certs, router)
    client = router or connect is not None
    endpoint = connect or f"{'tls' if certs else 'tcp'}/127.0.0.1:{port or free_port()}"
    # A fleet's peers stay on the default transport: with a dozen lowlatency peers a
    # gossip link dialled against an explicit connect can close both, and a process
    # left without world_sim never gets its scenario (protocol.shell.session.GREATER_ZID)
    lowlatency = False
    common = ["--run", run, "--log-level", log_level,
              *(["--zenoh-lowlatency"] if lowlatency else []),
              *(["--secure", str(certs)] if certs else [])]
    joins = ["--zenoh-mode", "client", "--connect", endpoint] if client else []
    peers = [n for n, _, _ in fleet_children(scenario)] + (["recorder"] if record else [])
    children: list[Child] = []
    if connect is not None:  # a router that is not there is one line, before any process
        with open_session(_Watch(keys, endpoint, lowlatency, certs, True).transport):
            pass
    try:
        if router:
            children.append(_router(endpoint, log_level, certs, logs, start_timeout))
        if "world_sim" in chosen:
            children.append(_world(
                ["--scenario", str(scenario_file), *common, *joins, "--wait-for",
                 ",".join([*peers, "launcher"]), "--start-timeout", str(start_timeout)],
                logs, None if client else endpoint, start_timeout))
        children += _spawn_vehicles(scenario, [*common, *(joins or ["--connect", endpoint])],
                                    logs, record, chosen)
        with _Watch(keys, endpoint, lowlatency, certs, client) as watch:
            if "world_sim" not in chosen:
                return _supervise_part(scenario, children, watch, logs, 2 * start_timeout)
            return _supervise(scenario, children, watch, logs, status,
                              [keys.alive(p) for p in ["world_sim", *peers]])
    finally:
        stop_all(children)
        if new_certs and certs is not None:
            for key in certs.glob("*.key"):
                key.unlink(missing_ok=True)


def _world(args: list[str], logs: Path, listen: str | None, start_timeout: float) -> Child:
    """world_sim with ``args``; with ``listen`` it listens there, and returns once it
    does, so the vehicles dial a listener that is there (none left retrying in the
    background)."""
    child = spawn("world_sim", "world_sim.process",
                  [*args, *(["--listen", listen] if listen else [])], logs)
    if listen:
        wait_for_listener(child, int(listen.rsplit(":", 1)[1]), start_timeout)
    return child


def _router(endpoint: str, log_level: str, certs: Path | None, logs: Path,
            start_timeout: float) -> Child:
    """A Zenoh router listening on ``endpoint`` (compose.run.router), once it listens;
    under --secure it enforces the fleet's ACL (every vehicle certificate in ``certs``)."""
    child = spawn("router", "compose.run.router", [
        "--listen", endpoint, "--log-level", log_level,
        *(["--secure", str(certs)] if certs else [])], logs)
    wait_for_listener(child, int(endpoint.rsplit(":", 1)[1]), start_timeout)
    return child


def _spawn_vehicles(scenario: Scenario, common: list[str], logs: Path,
                    record: str | None, chosen: Sequence[str]) -> list[Child]:
    """The ``chosen`` vehicles' processes, then the recorder (with ``record``), which
    reads the scenario file so it knows every vehicle's keys before the first frame."""
    children = [spawn(name, module, [*common, *own], logs)
                for name, module, own in fleet_children(scenario) if name in chosen]
    if record:
        children.append(spawn("recorder", "compose.record.recorder", [
            *common, "--out", record, "--from-frame-0", "--scenario",
            str(logs / "scenario.toml")], logs))
    return children


def fleet_certs(scenario: Scenario, logs: Path, secure: str | Path | None,
                new_certs: bool, router: bool = False) -> Path | None:
    """The run's certificates folder (None: not secured), made with ``new_certs`` (with
    the router's for ``router``); one line naming the first vehicle process a given
    folder has no certificate for."""
    if new_certs:
        made = logs / "certs"
        make_certs(made, [*LEAVES, *vehicle_processes(scenario)], router=router)
        return made
    if secure is None:
        return None
    folder = check_certs(Path(secure), router)
    for name in vehicle_processes(scenario):
        if not (folder / f"{name}.pem").is_file():
            raise CosimError(f"--secure {folder}: {name}.pem is missing: a fleet needs a "
                             "certificate for every vehicle's process (cosim up --secure "
                             "without a folder makes them)")
    return folder


def _died(scenario: Scenario, children: list[Child], watch: _Watch, logs: Path,
          but: Child | None = None) -> FleetUpResult | None:
    """The run's end when a process other than ``but`` died: every process stopped."""
    dead = next((c for c in children if c is not but and c.popen.poll() is not None), None)
    if dead is None:
        return None
    print(f"{dead.name} died with exit code {dead.popen.returncode}; log tail "
          f"({dead.log_path}):\n{dead.tail()}", flush=True)
    codes = stop_all(children)
    return FleetUpResult("error", ExitCode.CHILD_DIED, logs, watch.ends(scenario),
                         exit_codes=codes)


def _supervise_part(scenario: Scenario, children: list[Child], watch: _Watch, logs: Path,
                    start_timeout: float) -> FleetUpResult:
    """A host's part of a fleet without world_sim: run until world_sim's token, once
    seen, is gone; the outcome is the UGVs' ends as this host heard them."""
    world, seen = watch.keys.alive("world_sim"), False
    deadline = time.monotonic() + start_timeout
    while not seen or watch.live.is_alive(world):
        seen = seen or watch.live.is_alive(world)
        if not seen and time.monotonic() > deadline:
            print(f"world_sim did not come up within {start_timeout:.0f} s", flush=True)
            return FleetUpResult("error", ExitCode.PEER_UNAVAILABLE, logs,
                                 watch.ends(scenario), exit_codes=stop_all(children))
        if (ended := _died(scenario, children, watch, logs)) is not None:
            return ended
        time.sleep(0.1)
    time.sleep(0.2)  # the last events are on their way
    codes = stop_all(children)
    ends = watch.ends(scenario)
    kinds = {e.outcome for e in ends}
    outcome = next((k for k in ("running", "collision", "timeout") if k in kinds), "success")
    outcome = "error" if outcome == "running" else outcome
    code = OUTCOME_EXIT.get(outcome, ExitCode.CHILD_DIED)
    return FleetUpResult(outcome, int(code), logs, ends, exit_codes=codes)


def _supervise(scenario: Scenario, children: list[Child], watch: _Watch, logs: Path,
               status: Callable[[str], None] | None, peers: list[str]) -> FleetUpResult:
    world = next(c for c in children if c.name == "world_sim")
    next_status = time.monotonic() + 1.0
    while world.popen.poll() is None:
        watch.declare_when_linked(peers)
        time.sleep(0.1)
        if (ended := _died(scenario, children, watch, logs, world)) is not None:
            return ended
        if status is not None and time.monotonic() >= next_status:
            next_status += 1.0
            status(watch.status(scenario))
    code = int(world.popen.returncode)
    time.sleep(0.2)  # the last events are on their way
    codes = {**_stop_recorder_last(children), "world_sim": code}
    for child in children:
        if child.name not in ("recorder", "router") and not child.counted():
            print(f"{child.name} ended (exit {codes[child.name]}) without its counts line; "
                  f"log tail ({child.log_path}):\n{child.tail(5)}", flush=True)
    digest = _DIGEST.search(world.log())
    outcome = OUTCOMES.get(code, "error")
    exit_code = code if outcome != "error" or code in (2, 5, 130) else ExitCode.CHILD_DIED
    recorder = next((c for c in children if c.name == "recorder"), None)
    if recorder is not None and codes["recorder"] != 0:
        outcome, exit_code = "error", codes["recorder"]
    return FleetUpResult(outcome, exit_code, logs, watch.ends(scenario),
                         digest.group(1) if digest else "", codes)


RECORDER_GRACE = 30.0
"""Seconds the recorder may take, once stopped, to write what it still holds: a fleet's
frames come faster than it converts them on a busy machine."""


def _stop_recorder_last(children: list[Child]) -> dict[str, int]:
    """Every process's exit status; the recorder stopped after the others, with
    RECORDER_GRACE, so its last frames are written rather than killed."""
    codes = stop_all([c for c in children if c.name != "recorder"])
    for child in children:
        if child.name == "recorder":
            codes[child.name] = child.stop(grace=RECORDER_GRACE)
    return codes


def report(result: FleetUpResult) -> str:
    """The fleet's outcome line, one line per UGV, the digest and where the logs are."""
    return "\n".join([outcome_lines(result.outcome, result.ends),
                      f"fleet digest {result.digest or '(none)'} (processes; logs in "
                      f"{result.log_dir})"])
