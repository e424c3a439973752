"""Several hosts, really: world_sim, the observer and the planner each in its own network
namespace, joined only through a cosim-router on a bridge, with compose/zenoh's configs.

The test makes the namespaces, veth pairs and the bridge, and removes them; it skips
with the reason where ``ip netns`` is not permitted (not root, no iproute2, a sandbox).
The mission's trajectory must equal the single-host lockstep run's (= the in-process
twin's, tests/integration/test_lockstep.py).
"""

from __future__ import annotations

import subprocess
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
from tests.integration.netns import GATEWAY, ROOT, dump_logs
from tests.integration.netns import hosts as make_hosts
from tests.integration.netns import start as _start

pytestmark = pytest.mark.integration

NODES = ("world_sim", "uav_observer", "ugv_planner")
DEADLINE = 60.0
ROUTER = f"tcp/{GATEWAY}:7447"


@pytest.fixture
def hosts() -> Iterator[dict[str, str]]:
    """One namespace per process on a bridge in the root namespace (the router's host)."""
    with make_hosts(NODES) as spaces:
        yield spaces


def _config(name: str, tmp: Path, documented: str) -> Path:
    """compose/zenoh/<name>.json5 as documented, its ``documented`` endpoint made ROUTER."""
    text = (ROOT / "compose" / "zenoh" / f"{name}.json5").read_text()
    assert f'"{documented}"' in text
    path = tmp / f"{name}.json5"
    path.write_text(text.replace(f'"{documented}"', f'"{ROUTER}"'))
    return path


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
        dump_logs(tmp_path)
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
