"""A fleet across hosts: world_sim and the drones' observers on one host, the UGVs'
planners (and the fuser of the UGV both drones serve) on two others, every process a
client of one cosim-router on the bridge, all under ``--secure``.

Each host is a network namespace (tests/integration/netns.py) running ``cosim up FLEET
--run RUN --connect tls/ROUTER --secure CERTS --only PARTS``; the only way between them
is the router, whose certificate names the bridge's address. The fleet digest
(world_sim.fleet_world.FleetDigest) the world's host prints equals the one-host run's
(``cosim up --router --secure``, on loopback) and the in-process episode's, and every
host reports the same per-vehicle outcomes.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from compose.run.fleet_inprocess import run_fleet_episode
from protocol.fleet_processes import vehicle_processes
from protocol.scenario import load_scenario
from protocol.shell.certs import LEAVES, make_certs
from tests.fleets import (
    DIGEST,
    VEHICLE_END,
    Drone,
    fleet_toml,
    start_cosim,
    vehicle_ends,
    write_fleet,
)
from tests.integration.netns import GATEWAY, dump_logs, hosts, start

pytestmark = pytest.mark.integration

FLEET = fleet_toml(
    "fleet-hosts", seed=3, ugvs="abc",
    uavs=(Drone("west", (2.5, 5.0), ("a", "c")), Drone("east", (7.5, 5.0), ("b", "c"))),
    obstacles=3, planner="sampling", perception="tracker", sensing_radius=7.0)
"""Three UGVs whose paths cross in the middle of 10 x 10 m, two drones; UGV c, served
by both, plans on their fused lists."""
PARTS = {"world": "world,drones", "ugvs1": "ugv:a,ugv:b", "ugvs2": "ugv:c"}
"""What each host runs (cosim up --only)."""
ROUTER = f"tls/{GATEWAY}:7447"
DEADLINE = 60.0


@pytest.fixture
def spaces() -> Iterator[dict[str, str]]:
    with hosts(list(PARTS)) as made:
        yield made


def _listening(router: subprocess.Popen[bytes], log: Path) -> None:
    """Wait for the router's "listening on" line (it binds before it logs it)."""
    deadline = time.monotonic() + DEADLINE
    while "listening on" not in log.read_text():
        assert router.poll() is None, f"the router exited {router.returncode}"
        assert time.monotonic() < deadline, f"the router did not listen in {DEADLINE:.0f} s"
        time.sleep(0.05)


def test_a_fleet_split_across_hosts_reaches_the_one_host_digest(
        spaces: dict[str, str], tmp_path: Path, run_name: str) -> None:
    path = write_fleet(tmp_path, FLEET, "fleet-hosts.toml")
    scenario = load_scenario(path)
    certs = tmp_path / "certs"
    make_certs(certs, [*LEAVES, *vehicle_processes(scenario)], hosts=[GATEWAY], router=True)
    one_host = start_cosim("up", str(path), "--quiet", "--router", "--secure", str(certs),
                           "--log-dir", str(tmp_path / "one-host"))
    router_log = tmp_path / "router.log"
    router = start(["-m", "compose.run.router", "--listen", ROUTER, "--secure", str(certs)],
                   router_log)
    parts: dict[str, subprocess.Popen[bytes]] = {}
    try:
        _listening(router, router_log)
        for host, only in PARTS.items():
            (tmp_path / host).mkdir()
            parts[host] = start(["-m", "compose", "up", str(path), "--quiet", "--run",
                                 run_name, "--connect", ROUTER, "--secure", str(certs),
                                 "--only", only, "--log-dir", str(tmp_path / host)],
                                tmp_path / host / "cosim-up.out", spaces[host])
        twin = run_fleet_episode(scenario)  # while the processes run
        codes = {host: p.wait(timeout=DEADLINE * 4) for host, p in parts.items()}
        single = one_host.communicate(timeout=DEADLINE * 4)[0]
        outs = {host: (tmp_path / host / "cosim-up.out").read_text() for host in PARTS}
        assert codes == dict.fromkeys(PARTS, 0), outs
        assert one_host.returncode == 0, single
        assert DIGEST.findall(outs["world"]) == [twin.trajectory], outs["world"]
        assert DIGEST.findall(single) == [twin.trajectory], single
        expected = vehicle_ends(twin)
        for host, out in outs.items():  # every host heard every vehicle's end
            assert VEHICLE_END.findall(out) == expected, (host, out)
        logs = {host: sorted(p.stem for p in (tmp_path / host).glob("*.log"))
                for host in PARTS}
        assert logs == {"world": ["uav_observer-east", "uav_observer-west", "world_sim"],
                        "ugvs1": ["ugv_planner-a", "ugv_planner-b"],
                        "ugvs2": ["ugv_observer-c", "ugv_planner-c"]}
    except BaseException:
        dump_logs(tmp_path)
        for host in parts:
            print(f"===== {host}: cosim up output\n"
                  f"{(tmp_path / host / 'cosim-up.out').read_text()}")
        raise
    finally:
        for p in [*parts.values(), router]:
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
        if one_host.poll() is None:
            one_host.kill()
            one_host.communicate()
