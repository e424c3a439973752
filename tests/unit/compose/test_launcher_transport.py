"""Which Zenoh transport and sockets ``cosim up`` picks for a run (every process takes the
flags), and where it places the stack's processes."""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import pytest

from compose.run.launcher import LOWLATENCY_MAX_OBSTACLES, lowlatency_for, spawn, stack_cpu, up
from compose.run.local_sockets import PATH_MAX, SocketDir, unix_sockets
from protocol.errors import CosimError
from protocol.scenario import load_scenario, with_overrides
from protocol.shell.process import transport_options
from protocol.shell.session import check_endpoint
from world_sim.process import parse_args

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"


def test_small_worlds_without_a_router_run_on_the_lowlatency_transport() -> None:
    base = load_scenario(PAPER)
    small = with_overrides(base, {"obstacles.count": LOWLATENCY_MAX_OBSTACLES})
    big = with_overrides(base, {"obstacles.count": LOWLATENCY_MAX_OBSTACLES + 1})
    assert lowlatency_for(small)
    assert not lowlatency_for(small, router=True)
    assert not lowlatency_for(big)


def test_the_lowlatency_flag_reaches_the_transport_options() -> None:
    assert transport_options(parse_args(["--zenoh-lowlatency"]), "world_sim").lowlatency
    assert not transport_options(parse_args([]), "world_sim").lowlatency


def test_lockstep_stacks_share_the_first_allowed_cpu_and_realtime_ones_are_not_pinned(
        monkeypatch: pytest.MonkeyPatch) -> None:
    lockstep = with_overrides(load_scenario(PAPER), {"timing.mode": "lockstep"})
    realtime = with_overrides(lockstep, {"timing.mode": "realtime"})
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {3, 1, 2})
    assert stack_cpu(lockstep) == 1
    assert stack_cpu(realtime) is None
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {5})
    assert stack_cpu(lockstep) is None  # one CPU: nothing to choose


def test_a_spawned_child_runs_on_the_cpu_it_was_given(tmp_path: Path) -> None:
    cpu = max(os.sched_getaffinity(0))
    child = spawn("sleeper", "timeit", ["-n", "1", "-r", "1", "import time; time.sleep(30)"],
                  tmp_path, cpu)
    try:
        assert os.sched_getaffinity(child.popen.pid) == {cpu}
    finally:
        child.kill()


def test_peer_runs_talk_over_unix_sockets_and_tls_or_a_router_keep_tcp() -> None:
    assert unix_sockets("auto", secure=False, router=False)
    assert not unix_sockets("auto", secure=True, router=False)
    assert not unix_sockets("auto", secure=False, router=True)
    assert not unix_sockets("tcp", secure=False, router=False)
    assert unix_sockets("unix", secure=False, router=False)
    with pytest.raises(ValueError, match="TLS"):
        unix_sockets("unix", secure=True, router=False)
    with pytest.raises(ValueError, match="router"):
        unix_sockets("unix", secure=False, router=True)
    with pytest.raises(ValueError, match="'udp' is not one of auto, unix, tcp"):
        unix_sockets("udp", secure=False, router=False)  # type: ignore[arg-type]


def test_a_run_socket_folder_names_one_short_socket_a_process_and_goes_with_the_run() -> None:
    folder = SocketDir()
    try:
        world, observer = folder.endpoint("world_sim"), folder.endpoint("uav_observer")
        assert world == f"unixsock-stream/{folder.path}/world_sim.sock" != observer
        assert check_endpoint(world) == world
        with pytest.raises(ValueError, match="longer than"):
            folder.endpoint("x" * 100)
    finally:
        folder.remove()
    assert not folder.path.exists()


@pytest.mark.parametrize(("options", "says"), [
    ({"router": True}, "a router run joins its clients over TCP"),
    ({"new_certs": True}, "TLS (--secure) runs over TCP")])
def test_up_refuses_unix_sockets_for_tls_or_a_router_before_it_makes_anything(
        options: dict[str, bool], says: str, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # the run's folders go here
    with pytest.raises(CosimError, match=re.escape(f"up: unix sockets: {says}")):
        up(load_scenario(PAPER), "refused", sockets="unix", status=None, **options)
    assert list(tmp_path.iterdir()) == []  # no log folder, no certificates, no keys


def test_a_run_socket_folder_is_in_the_temporary_directory_unless_too_long(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    short = Path(tempfile.mkdtemp(prefix="t-", dir="/tmp"))  # pytest's tmp_path may be long
    try:
        monkeypatch.setattr(tempfile, "tempdir", str(short))
        near = SocketDir("near")
        assert near.path.parent == short
        assert near.path.name.startswith("cosim-near-")
        assert (near.path.stat().st_mode & 0o777) == 0o700
        near.remove()
        assert list(short.iterdir()) == []
    finally:
        short.rmdir()
    deep = tmp_path / ("d" * max(1, PATH_MAX - len(str(tmp_path))))
    deep.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(deep))
    far = SocketDir("far")
    try:
        assert far.path.parent == Path("/tmp")
        assert len(far.endpoint("uav_observer")) <= len("unixsock-stream/") + PATH_MAX
    finally:
        far.remove()
