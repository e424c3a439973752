"""A fleet across hosts: which processes a host's ``--only`` starts, the flags it needs,
and what a client behind the router lets it bring in under ``--secure``.

The run itself, across network namespaces, is tests/integration/test_fleet_netns.py.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from protocol.errors import CosimError
from protocol.fleet_processes import select_processes
from protocol.scenario import Scenario, load_scenario
from protocol.shell.certs import IDENTITIES
from protocol.shell.session import access_control

ROOT = Path(__file__).resolve().parents[3]
FLEET = ROOT / "compose" / "scenarios" / "fleet.toml"


@pytest.fixture(scope="module")
def fleet() -> Scenario:
    return load_scenario(FLEET)


def test_only_names_world_drones_and_each_ugvs_planner_with_its_fuser(
        fleet: Scenario) -> None:
    assert select_processes(fleet, ["world", "drones"]) == [
        "world_sim", "uav_observer-west", "uav_observer-east"]
    assert select_processes(fleet, ["ugv:a", "drone:east"]) == [
        "ugv_planner-a", "ugv_observer-a", "uav_observer-east"]
    everything = select_processes(fleet, ["world", "drones", "ugvs"])
    assert sorted(everything) == sorted(["world_sim", *(
        f"{base}-{u}" for u in "abcde" for base in ("ugv_planner", "ugv_observer")),
        "uav_observer-west", "uav_observer-east"])


@pytest.mark.parametrize(("only", "why"), [
    (["ugv:z"], "--only: 'ugv:z' is not a part of 'fleet'"),
    (["drone:a"], "--only: 'drone:a' is not a part of 'fleet'"),
    (["wrld"], "--only: 'wrld' is not a part of 'fleet'"),
    (["ugvs", "ugv:b"], "--only: 'ugv:b' names ugv_planner-b a second time")])
def test_a_bad_part_is_refused_naming_it(fleet: Scenario, only: list[str], why: str) -> None:
    with pytest.raises(CosimError, match="^" + why.replace("(", r"\(")):
        select_processes(fleet, only)


def _may_put(acl: dict[str, object], identity: str, key: str) -> bool:
    owned = next(p["rules"] for p in acl["policies"]  # type: ignore[attr-defined]
                 if p["subjects"] == [identity])
    return any(zenoh.KeyExpr(e).intersects(zenoh.KeyExpr(key))
               for r in acl["rules"] if r["id"] in owned  # type: ignore[attr-defined]
               and "put" in r["messages"] for e in r["key_exprs"])


def test_a_client_lets_the_router_bring_in_every_vehicles_keys_only_in_a_fleet() -> None:
    fleet = access_control((*IDENTITIES, "ugv_planner-a", "uav_observer-w"), mode="client")
    for key in ("ugv/a/mavlink/command", "ugv/a/mavlink/telemetry", "uav/w/tracks",
                "uav/w/mavlink", "ugv/a/tracks", "ugv/a/plan"):
        assert _may_put(fleet, "router", f"cosim/r/{key}"), key
    assert not _may_put(fleet, "router", "cosim/r/elsewhere")
    one = access_control(IDENTITIES, mode="client")
    assert not _may_put(one, "router", "cosim/r/ugv/a/mavlink/command")
    assert _may_put(one, "router", "cosim/r/ugv/mavlink/command")


@pytest.mark.parametrize(("flags", "why"), [
    (["--only", "world"], "--only world: the other parts run elsewhere"),
    (["--only", "ugv:z", "--router"], "--only: 'ugv:z' is not a part of 'fleet'"),
    (["--connect", "tls/10.0.0.1:7447"], "--connect tls/10.0.0.1:7447: every host must "
                                         "name the same run"),
    (["--connect", "tcp/10.0.0.1:7447", "--router", "--run", "x"],
     "--connect tcp/10.0.0.1:7447: joins a router already running"),
    (["--connect", "tls/10.0.0.1:7447", "--run", "x", "--secure"],
     "--connect tls/10.0.0.1:7447: --secure needs the folder every host shares"),
    (["--connect", "tcp/10.0.0.1:99999", "--run", "x"], "port 99999 is not 0-65535")])
def test_cosim_up_refuses_a_bad_host_split_in_one_line(flags: list[str], why: str) -> None:
    done = subprocess.run([sys.executable, "-m", "compose", "up", "fleet", *flags],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert why in done.stderr


def test_only_is_refused_for_a_one_vehicle_scenario() -> None:
    done = subprocess.run([sys.executable, "-m", "compose", "up", "paper", "--only",
                           "world"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "--only world: a fleet's option, and 'paper' is not a fleet" in done.stderr


def test_a_router_that_is_not_there_is_one_line_before_any_process(tmp_path: Path) -> None:
    from compose.run.launcher import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    done = subprocess.run([sys.executable, "-m", "compose", "up", "fleet", "--only",
                           "world,drones", "--connect", endpoint, "--run", "x",
                           "--log-dir", str(tmp_path)], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 5, done.stderr
    assert done.stderr.strip().splitlines() == [
        f"cosim up: error: cannot open the Zenoh session (client, listen [], connect "
        f"['{endpoint}']): Unable to connect to any of [Single({endpoint})]!"]
    assert not list(tmp_path.glob("*.log"))  # no process was started
