"""Bad ``--view`` options are one line and exit 2 before any process starts."""

from __future__ import annotations

import signal
import socket
from pathlib import Path

import pytest

from compose.cli.main import main

PAPER = str(Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml")


def test_a_taken_view_port_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = main(["up", PAPER, "--view", "--view-port", str(port),
                     "--log-dir", str(tmp_path)])
    assert code == 2
    assert capsys.readouterr().err.startswith(f"cosim up: error: --view-port {port}: ")
    assert not list(tmp_path.glob("*.log"))  # nothing was started


def test_cosim_up_gives_back_the_sigterm_handler_it_found(tmp_path: Path) -> None:
    # run in-process (as tests and notebooks do), `cosim up` must not leave its handler
    # behind: a sweep's forked workers would inherit it
    before = signal.getsignal(signal.SIGTERM)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        main(["up", PAPER, "--view", "--view-port", str(taken.getsockname()[1]),
              "--log-dir", str(tmp_path)])
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.mark.parametrize("extra", [["--view-rate", "0"], ["--router"]])
def test_view_rate_and_router_are_refused(extra: list[str], tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--view", *extra, "--log-dir", str(tmp_path)]) == 2
    assert "cosim demo: error: --view" in capsys.readouterr().err
