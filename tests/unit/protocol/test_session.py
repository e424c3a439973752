"""Zenoh plumbing: bounded inboxes, endpoint checks, the secured config and its ACL."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from protocol.errors import CosimError
from protocol.shell.certs import LEAVES, cert_paths, make_certs
from protocol.shell.session import (
    GREATER_ZID,
    PUBLISHERS,
    Inbox,
    Received,
    TransportOptions,
    access_control,
    check_endpoint,
    zenoh_config,
)


def item(n: int) -> Received:
    return Received("k", bytes([n]), time.time_ns())


def test_a_full_inbox_drops_the_oldest_and_counts() -> None:
    inbox = Inbox(maxsize=3)
    for n in range(5):
        inbox.put(item(n))
    assert [i.payload[0] for i in inbox.drain()] == [2, 3, 4]
    assert inbox.overflows == 2
    assert inbox.dropped == {"inbox_overflows": 2, "oversized": 0}
    assert inbox.get(0.0) is None


def test_a_nudge_ends_a_wait_without_a_sample_and_on_put_can_nudge_another_inbox() -> None:
    truths, poses = Inbox(), Inbox()
    poses.on_put = truths.nudge
    poses.put(item(7))  # a pose arrives: the loop waiting on the truths wakes
    assert truths.get(None) is None  # would block forever without the nudge
    assert [i.payload[0] for i in poses.drain()] == [7]
    truths.put(item(1))
    truths.nudge()
    got = truths.get(None)
    assert got is not None
    assert got.payload == bytes([1])
    assert truths.get(0.0) is None  # the nudge was used up by the get that returned


def test_a_nudged_inbox_still_hands_out_what_waits() -> None:
    inbox = Inbox()
    inbox.put(item(3))
    inbox.nudge()
    got = inbox.get(None)
    assert got is not None
    assert got.payload == bytes([3])
    assert inbox.get(0.0) is None


@pytest.mark.parametrize("endpoint", ["tcp/127.0.0.1:7447", "tls/localhost:0",
                                      "tcp/[::1]:7447", "unixsock-stream//tmp/x.sock"])
def test_good_endpoints_pass(endpoint: str) -> None:
    assert check_endpoint(endpoint) == endpoint


@pytest.mark.parametrize(("endpoint", "reason"), [
    ("tcp/127.0.0.1", "is not PROTOCOL/HOST:PORT"),
    ("tcp/127.0.0.1:99999", "port 99999 is not 0-65535"),
    ("127.0.0.1:7447", "is not PROTOCOL/HOST:PORT")])
def test_bad_endpoints_are_one_line(endpoint: str, reason: str) -> None:
    with pytest.raises(CosimError, match=reason):
        check_endpoint(endpoint)


def test_the_acl_denies_by_default_and_lets_each_owner_put_its_keys() -> None:
    acl = access_control()
    assert acl["enabled"] is True
    assert acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}  # type: ignore[attr-defined]
    assert rules["put_ugv_planner"]["key_exprs"] == ["cosim/*/ugv/mavlink/command",
                                                     "cosim/*/ugv/plan"]
    assert rules["put_ugv_planner"]["flows"] == ["ingress"]
    assert "cosim/*/uav/tracks" in rules["put_uav_observer"]["key_exprs"]
    assert rules["token_recorder"]["key_exprs"] == ["cosim/*/alive/recorder"]
    assert "cosim/*/identity/world_sim/**" in rules["token_world_sim"]["key_exprs"]
    assert set(PUBLISHERS) == {"world_sim", "uav_observer", "ugv_observer", "ugv_planner"}
    subjects = {s["id"]: s for s in acl["subjects"]}  # type: ignore[attr-defined]
    assert subjects["ugv_planner"]["cert_common_names"] == ["ugv_planner"]
    assert set(subjects["everyone"]["cert_common_names"]) == set(LEAVES)


@pytest.mark.parametrize("mode", ["peer", "router"])
def test_the_router_certificate_is_nobody_to_a_peer_or_the_router(mode: str) -> None:
    acl = access_control(mode=mode)
    names = [n for s in acl["subjects"] for n in s["cert_common_names"]]  # type: ignore[attr-defined]
    assert "router" not in names
    assert not [r for r in acl["rules"] if "router" in str(r["id"])]  # type: ignore[attr-defined]


def test_a_client_lets_its_router_forward_the_leaves_keys_only() -> None:
    acl = access_control(mode="client")
    policy = next(p for p in acl["policies"]  # type: ignore[attr-defined]
                  if p["subjects"] == ["router"])
    rules = [r for r in acl["rules"] if r["id"] in policy["rules"]]  # type: ignore[attr-defined]
    puts = {k for r in rules if "put" in r["messages"] for k in r["key_exprs"]}
    owned = {f"cosim/*/{k}" for keys in PUBLISHERS.values() for k in keys}
    assert puts == owned
    assert "cosim/**" not in {k for r in rules for k in r["key_exprs"]}


def test_the_router_certificate_is_made_only_when_asked(tmp_path: Path) -> None:
    make_certs(tmp_path / "peer")
    assert not (tmp_path / "peer" / "router.pem").exists()
    assert (tmp_path / "peer" / "ugv_planner.pem").is_file()
    make_certs(tmp_path / "routed", router=True)
    assert (tmp_path / "routed" / "router.key").stat().st_mode & 0o077 == 0


def test_secure_configs_need_tls_endpoints_and_certificates(tmp_path: Path) -> None:
    with pytest.raises(CosimError, match="is missing"):
        zenoh_config(TransportOptions(listen=("tls/127.0.0.1:0",), secure=str(tmp_path),
                                      identity="ugv_planner"))
    make_certs(tmp_path)
    assert cert_paths(tmp_path, "ugv_planner").key.stat().st_mode & 0o077 == 0
    with pytest.raises(CosimError, match="is not tls/HOST:PORT"):
        zenoh_config(TransportOptions(listen=("tcp/127.0.0.1:0",), secure=str(tmp_path),
                                      identity="ugv_planner"))
    conf = zenoh_config(TransportOptions(listen=("tls/127.0.0.1:0",), secure=str(tmp_path),
                                         identity="ugv_planner"))
    assert '"enable_mtls":true' in conf.get_json("transport/link/tls").replace(" ", "")


def test_lowlatency_turns_qos_off_and_lets_only_the_greater_zid_of_listeners_dial() -> None:
    plain = zenoh_config(TransportOptions())
    assert plain.get_json("scouting/gossip/autoconnect_strategy") == "null"
    assert plain.get_json("transport/unicast/lowlatency") == "false"
    assert plain.get_json("transport/unicast/qos/enabled") == "true"
    fast = zenoh_config(TransportOptions(lowlatency=True))
    assert fast.get_json("transport/unicast/lowlatency") == "true"
    assert fast.get_json("transport/unicast/qos/enabled") == "false"
    assert fast.get_json("scouting/gossip/autoconnect_strategy") == GREATER_ZID.replace(" ", "")
    # nobody can dial a peer without a listener: it dials everyone itself
    deaf = zenoh_config(TransportOptions(listen=(), lowlatency=True))
    assert deaf.get_json("scouting/gossip/autoconnect_strategy") == "null"


def test_lowlatency_applies_on_top_of_a_config_file(tmp_path: Path) -> None:
    path = tmp_path / "peer.json5"
    path.write_text('{ mode: "peer", listen: { endpoints: ["tcp/127.0.0.1:0"] } }')
    conf = zenoh_config(TransportOptions(config_file=str(path), lowlatency=True))
    assert conf.get_json("transport/unicast/lowlatency") == "true"
    assert conf.get_json("transport/unicast/qos/enabled") == "false"
    assert conf.get_json("scouting/gossip/autoconnect_strategy") == GREATER_ZID.replace(" ", "")
    as_written = zenoh_config(TransportOptions(config_file=str(path)))
    assert as_written.get_json("transport/unicast/lowlatency") == "false"


def test_a_direct_handler_that_did_the_work_wakes_nobody_and_one_that_could_not_nudges() -> None:
    inbox = Inbox()
    done: list[int] = []

    def took_it() -> bool:
        done.extend(i.payload[0] for i in inbox.drain())
        return True

    inbox.direct = took_it
    inbox.put(item(1))
    assert done == [1]
    assert not inbox.wait(0.0)  # nothing left, no nudge: a waiting loop sleeps on

    def busy() -> bool:
        inbox.drain()  # even a handler that drained the queue and gave up wakes the loop
        return False

    inbox.direct = busy
    inbox.put(item(2))
    assert inbox.wait(0.0)
    assert not inbox.wait(0.0)  # the nudge is consumed


def test_a_shared_step_runs_on_one_thread_at_a_time_and_hands_its_failure_to_the_loop() -> None:
    from protocol.shell.session import SharedStep

    step = SharedStep()
    ran: list[str] = []
    assert step.attempt(lambda: ran.append("subscriber") is None)
    with step.lock:  # the loop is running it: a subscriber does not wait, nor run it
        assert not step.attempt(lambda: ran.append("blocked") is None)
    assert ran == ["subscriber"]
    step.raise_failure()  # nothing failed yet

    def broken() -> bool:
        raise RuntimeError("decode failed")

    assert not step.attempt(broken)
    assert not step.lock.locked()
    with pytest.raises(RuntimeError, match="decode failed"):
        step.raise_failure()
