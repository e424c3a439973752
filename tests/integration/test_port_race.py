"""``cosim up``'s listen port taken between being chosen and being bound.

:func:`compose.run.ports.free_port` only says a port *was* free: another process may bind
it before world_sim (or the router) does. The test makes that happen for certain: the
first port chosen is one a socket of the test already listens on. The run must then go
on, on a port chosen again, to the episode's own outcome; a port the caller named is not
replaced but refused in one line naming the listener's error.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import compose.run.launcher as launcher
from compose.run.ports import ADDRESS_IN_USE, free_port
from protocol.errors import CosimError, ExitCode
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
SHORT = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                       {"obstacles.count": 0})


@pytest.fixture
def taken() -> Iterator[int]:
    """A loopback port another process (here: the test) listens on."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield int(s.getsockname()[1])


@pytest.mark.parametrize("router", [False, True])
def test_a_port_taken_after_it_was_chosen_is_chosen_again(
        taken: int, router: bool, tmp_path: Path, monkeypatch: Any, capsys: Any,
        run_name: str) -> None:
    chosen = iter([taken])
    monkeypatch.setattr(launcher, "free_port", lambda: next(chosen, None) or free_port())
    result = launcher.up(SHORT, run_name, router=router, status=None,
                         log_dir=tmp_path / "logs")
    assert (result.outcome, result.exit_code) == ("success", ExitCode.SUCCESS)
    assert "choosing another port" in capsys.readouterr().err


def test_a_named_port_that_is_taken_is_refused(taken: int, tmp_path: Path,
                                               run_name: str) -> None:
    with pytest.raises(CosimError, match=ADDRESS_IN_USE):
        launcher.up(SHORT, run_name, status=None, log_dir=tmp_path / "logs", port=taken)
