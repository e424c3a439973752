"""The README's main job: ``cosim demo`` runs the processes and draws the episode."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.cli import main

pytestmark = pytest.mark.integration


def test_demo_runs_the_processes_with_the_tracker_and_draws(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo.png"
    code = main(["demo", "--plot", str(out), "--quiet", "--log-dir", str(tmp_path / "logs")])
    printed = capsys.readouterr().out
    assert code == 0
    assert "paper seed 1, 5 obstacles, lockstep" in printed
    assert any(f"outcome={o}" in printed for o in ("success", "collision", "timeout"))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "tracker perception" in (tmp_path / "logs" / "uav_observer.log").read_text()
