"""The launcher's temporary log folder: removed after a clean run, kept (and named) after a
failed one. Real processes; the temporary directory is the test's own."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from compose.run.launcher import up
from protocol.errors import ExitCode
from protocol.scenario import load_scenario, with_overrides

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
SHORT = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                       {"obstacles.count": 0, "waypoints": [[3.0, 1.0]]})
"""A two-metre leg with nothing in the way: over in about 20 lockstep frames."""


@pytest.fixture
def temp_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    return tmp_path


def test_a_clean_run_leaves_no_log_folder(temp_dir: Path, run_name: str) -> None:
    result = up(SHORT, run_name, status=None)

    assert (result.outcome, result.exit_code) == ("success", ExitCode.SUCCESS)
    assert not result.logs_kept
    assert list(temp_dir.glob(f"cosim-{run_name}-*")) == []
    assert str(result.log_dir) not in result.logs  # a report line names no removed folder


def test_a_failed_run_keeps_its_logs_and_says_where(temp_dir: Path, run_name: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    # the others cannot come up within 10 ms: world_sim gives up (peer unavailable)
    result = up(SHORT, run_name, status=None, start_timeout=0.01)

    assert result.outcome == "error"
    assert result.exit_codes["world_sim"] == ExitCode.PEER_UNAVAILABLE
    assert result.logs_kept
    assert result.logs == f"logs in {result.log_dir}"
    assert result.log_dir.parent == temp_dir
    assert "not alive after" in (result.log_dir / "world_sim.log").read_text()
    assert f"logs kept in {result.log_dir}" in capsys.readouterr().err
