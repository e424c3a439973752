"""Several hosts, really: world_sim, the observer and the planner each in its own network
namespace, joined only through a cosim-router on a bridge, with compose/zenoh's configs.

The test makes the namespaces, veth pairs and the bridge, and removes them; it skips
with the reason where ``ip netns`` is not permitted (not root, no iproute2, a sandbox).
The mission's trajectory must equal the single-host lockstep run's (= the in-process
twin's, tests/integration/test_lockstep.py).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from compose.run.inprocess import run_episode
from compose.run.toml_out import scenario_to_toml
from protocol.codec import decode
from protocol.keys import RunKeys
from protocol.messages import WorldTruth
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
NODES = ("world_sim", "uav_observer", "ugv_planner")
DEADLINE = 60.0
TAG = f"c{os.getpid() % 100000}"
SUBNET = f"10.{200 + os.getpid() % 50}.{os.getpid() % 250}"
ROUTER = f"tcp/{SUBNET}.1:7447"


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


def _must(*args: str) -> None:
    done = _ip(*args)
    assert done.returncode == 0, f"ip {' '.join(args)}: {done.stderr.strip()}"


def _skip_reason() -> str | None:
    if not sys.platform.startswith("linux") or shutil.which("ip") is None:
        return "needs Linux with iproute2 (ip netns)"
    probe = f"{TAG}probe"
    made = _ip("netns", "add", probe)
    if made.returncode != 0:
        return f"ip netns is not permitted here: {made.stderr.strip()}"
    _ip("netns", "delete", probe)
    return None


@pytest.fixture
def hosts() -> Iterator[dict[str, str]]:
    """One namespace per process on a bridge in the root namespace (the router's host)."""
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    bridge = f"{TAG}br"
    spaces = {name: f"{TAG}{i}" for i, name in enumerate(NODES)}
    try:
        _must("link", "add", bridge, "type", "bridge")
        _must("addr", "add", f"{SUBNET}.1/24", "dev", bridge)
        _must("link", "set", bridge, "up")
        for i, ns in enumerate(spaces.values()):
            outer, inner = f"{ns}a", f"{ns}b"
            _must("netns", "add", ns)
            _must("link", "add", outer, "type", "veth", "peer", "name", inner)
            _must("link", "set", inner, "netns", ns)
            _must("link", "set", outer, "master", bridge, "up")
            _must("-n", ns, "addr", "add", f"{SUBNET}.{10 + i}/24", "dev", inner)
            _must("-n", ns, "link", "set", inner, "up")
            _must("-n", ns, "link", "set", "lo", "up")
        yield spaces
    finally:
        for ns in spaces.values():
            _ip("netns", "delete", ns)  # takes its veth pair with it
        _ip("link", "delete", bridge)


def _config(name: str, tmp: Path, documented: str) -> Path:
    """compose/zenoh/<name>.json5 as documented, its ``documented`` endpoint made ROUTER."""
    text = (ROOT / "compose" / "zenoh" / f"{name}.json5").read_text()
    assert f'"{documented}"' in text
    path = tmp / f"{name}.json5"
    path.write_text(text.replace(f'"{documented}"', f'"{ROUTER}"'))
    return path


def _start(argv: list[str], log: Path, ns: str | None = None) -> subprocess.Popen[bytes]:
    prefix = ["ip", "netns", "exec", ns] if ns else []
    with log.open("wb") as f:
        return subprocess.Popen([*prefix, sys.executable, *argv], cwd=ROOT,
                                stdin=subprocess.DEVNULL, stdout=f, stderr=subprocess.STDOUT,
                                start_new_session=True)


def _wait(condition: Any, what: str, procs: dict[str, subprocess.Popen[bytes]]) -> None:
    deadline = time.monotonic() + DEADLINE
    while not condition():
        for name, p in procs.items():
            assert p.poll() is None or name == "world_sim", f"{name} exited {p.returncode}"
        assert time.monotonic() < deadline, f"no {what} after {DEADLINE:.0f} s"
        time.sleep(0.02)


def test_three_hosts_through_a_router_equal_the_single_host_run(
        hosts: dict[str, str], tmp_path: Path, run_name: str) -> None:
    scenario = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                              {"seed": 2})
    twin = run_episode(scenario, record=True)
    assert twin.recording is not None
    (tmp_path / "scenario.toml").write_text(scenario_to_toml(scenario))
    client = _config("client", tmp_path, "tcp/zenoh-router:7447")
    router_cfg = _config("router", tmp_path, "tcp/0.0.0.0:7447")
    procs: dict[str, subprocess.Popen[bytes]] = {}
    truths: list[bytes] = []
    alive: set[str] = set()
    lock = threading.Lock()
    keys = RunKeys(run_name)
    try:
        procs["router"] = _start(["-m", "compose.run.router", "--zenoh-config", str(router_cfg)],
                                 tmp_path / "router.log")
        conf = zenoh.Config.from_file(str(client))
        with zenoh.open(conf) as session:
            def on_truth(sample: zenoh.Sample) -> None:
                truths.append(sample.payload.to_bytes())

            def on_alive(sample: zenoh.Sample) -> None:
                with lock:
                    if sample.kind == zenoh.SampleKind.PUT:
                        alive.add(str(sample.key_expr))

            sub = session.declare_subscriber(keys.world_truth, on_truth)
            live = session.liveliness().declare_subscriber(f"{keys.prefix}/alive/**", on_alive,
                                                           history=True)
            common = ["--run", run_name, "--zenoh-config", str(client)]
            procs["world_sim"] = _start(
                ["-m", "world_sim.process", *common, "--scenario",
                 str(tmp_path / "scenario.toml"), "--wait-for",
                 "uav_observer,ugv_planner,tester"], tmp_path / "world_sim.log",
                hosts["world_sim"])
            procs["uav_observer"] = _start(["-m", "uav_observer.process", *common],
                                           tmp_path / "uav_observer.log", hosts["uav_observer"])
            procs["ugv_planner"] = _start(["-m", "ugv_planner.process", *common],
                                          tmp_path / "ugv_planner.log", hosts["ugv_planner"])
            _wait(lambda: {keys.alive(n) for n in NODES} <= alive, "liveliness", procs)
            token = session.liveliness().declare_token(keys.alive("tester"))
            procs["world_sim"].wait(timeout=DEADLINE * 2)
            token.undeclare()
            sub.undeclare()
            live.undeclare()
    except BaseException:
        for log in sorted(tmp_path.glob("*.log")):
            print(f"===== {log.name}\n{log.read_text()}")
        raise
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=10)

    seen = [decode(b, WorldTruth) for b in truths]
    assert procs["world_sim"].returncode == {"success": 0, "collision": 3}[twin.outcome]

    def trajectory(ts: list[WorldTruth]) -> list[tuple[Any, ...]]:
        return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy) for t in ts]

    assert trajectory(seen) == trajectory(twin.recording.truths)
