"""The process life cycle every shell shares: clear exits instead of tracebacks."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from protocol.errors import CosimError, PeerUnavailable
from protocol.keys import RunKeys
from protocol.shell.process import Stopped, fetch_scenario, open_session
from protocol.shell.session import TransportOptions

ROOT = Path(__file__).resolve().parents[3]
LONE = TransportOptions(listen=(), connect=())
"""A session that talks to nobody: no world_sim answers."""


def test_fetch_without_world_sim_is_peer_unavailable() -> None:
    expected = "no scenario on cosim/lonely/world/scenario"
    with open_session(LONE) as session, pytest.raises(PeerUnavailable, match=expected):
        fetch_scenario(session, RunKeys("lonely"), threading.Event(), timeout=0.3)


def test_fetch_interrupted_by_a_signal_is_stopped_not_an_error() -> None:
    stop = threading.Event()
    stop.set()
    with open_session(LONE) as session, pytest.raises(Stopped):
        fetch_scenario(session, RunKeys("lonely"), stop, timeout=30.0)


def test_a_port_in_use_is_a_clear_error() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        endpoint = f"tcp/127.0.0.1:{busy.getsockname()[1]}"
        with pytest.raises(CosimError, match="cannot open the Zenoh session"):
            open_session(TransportOptions(listen=(endpoint,)))
        done = subprocess.run(
            [sys.executable, "-m", "world_sim.process", "--scenario",
             str(ROOT / "compose" / "scenarios" / "paper.toml"), "--listen", endpoint,
             "--run", "busy"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "Address already in use" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_bad_run_name_exits_2_with_one_line() -> None:
    done = subprocess.run([sys.executable, "-m", "ugv_planner.process", "--run", "a/b"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "run: 'a/b' must be" in done.stderr
    assert "Traceback" not in done.stderr
