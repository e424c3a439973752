"""The README's main job: ``cosim demo`` runs the processes and draws the episode."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.cli.main import main

pytestmark = pytest.mark.integration


def test_demo_runs_the_processes_with_the_tracker_and_draws(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo.png"
    code = main(["demo", "--plot", str(out), "--quiet", "--log-dir", str(tmp_path / "logs")])
    printed = capsys.readouterr().out
    assert code == 0
    assert "paper seed 1, 5 obstacles, lockstep" in printed
    # The first impression: the default seed shows the avoidance working, and says so.
    assert "outcome=success" in printed
    assert f"what {out} shows:" in printed
    assert "seed 1: the paper's planner detours and reaches the goal" in printed
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "tracker perception" in (tmp_path / "logs" / "uav_observer.log").read_text()
