"""What a clean ``cosim up`` leaves behind: no private keys, no logs it made itself; and
``cosim record`` saying what it does at its default log level."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
DEADLINE = 120.0
"""Deadline (s) of a whole mission on a loaded machine: a failure guard, not a limit."""
OUTCOMES = (0, 3, 4)


def _cosim(args: list[str], tmp: Path) -> subprocess.CompletedProcess[str]:
    """``cosim ARGS`` with its temporary folder (TMPDIR) in ``tmp``."""
    tmp.mkdir(exist_ok=True)
    return subprocess.run([sys.executable, "-m", "compose.cli.main", *args], cwd=ROOT,
                          env={**os.environ, "TMPDIR": str(tmp)}, capture_output=True,
                          text=True, timeout=DEADLINE, check=False)


def test_secure_without_a_folder_leaves_no_private_key(tmp_path: Path) -> None:
    tmp = tmp_path / "tmp"
    done = _cosim(["up", "paper", "--secure", "--quiet"], tmp)
    assert done.returncode in OUTCOMES, done.stdout + done.stderr
    assert "secure" in done.stdout
    assert list(tmp.rglob("*.key")) == []
    assert list(tmp.iterdir()) == []  # the log folder (and its certs/) went with the run


def test_secure_with_a_log_dir_keeps_certificates_there_but_no_key(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    done = _cosim(["up", "paper", "--secure", "--quiet", "--log-dir", str(logs)],
                  tmp_path / "tmp")
    assert done.returncode in OUTCOMES, done.stdout + done.stderr
    assert (logs / "certs" / "ca.pem").is_file()  # where the help says
    assert list(tmp_path.rglob("*.key")) == []


def test_view_without_a_client_says_what_it_waits_for_and_tidies_its_logs(
        tmp_path: Path) -> None:
    tmp = tmp_path / "tmp"
    done = _cosim(["up", "paper", "--quiet", "--view", "--view-port", "0", "--view-wait", "0",
                   "--view-rate", "20"], tmp)
    assert done.returncode in OUTCOMES, done.stdout + done.stderr
    assert "or after 0 s without one (--view-wait S to change it" in done.stdout
    assert "logs removed after a clean run" in done.stdout
    assert list(tmp.iterdir()) == []


def test_record_says_when_it_starts_and_what_it_wrote(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "compose.cli.main", "record", "--run", f"rec-{os.getpid()}",
         "--out", str(out), "--connect", "tcp/127.0.0.1:1"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    try:
        deadline = time.monotonic() + 30.0
        while not out.exists():  # the file is made just before the start line
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the recorder never opened its file"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, err
    assert f"recording cosim/rec-{os.getpid()}/** to {out}" in err
    assert f"wrote 0 messages to {out}" in err
    assert "frames received 0 of 0 published" in err
