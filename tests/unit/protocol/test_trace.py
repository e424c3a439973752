"""protocol.shell.trace: marks kept per frame, written on request, nothing without COSIM_TRACE."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from protocol.shell import trace


@pytest.fixture
def fresh(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(trace, "_marks", [])
    monkeypatch.setattr(trace, "_pending", [])


@pytest.mark.usefixtures("fresh")
def test_marks_without_a_tick_belong_to_the_next_frame(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    trace.mark("in truth")
    trace.mark("decoded")
    trace.frame(7)
    trace.mark("put", 7)
    trace.mark("in truth")  # the next frame's
    trace.frame(8)
    monkeypatch.setattr(trace, "FOLDER", str(tmp_path / "t"))
    trace.dump("uav_observer")
    marks = json.loads((tmp_path / "t" / "uav_observer.json").read_text())
    assert [(tick, stage) for tick, stage, _ in marks] == [
        (7, "in truth"), (7, "decoded"), (7, "put"), (8, "in truth")]
    times = [ns for _, _, ns in marks]
    assert times == sorted(times)


@pytest.mark.usefixtures("fresh")
def test_without_a_folder_nothing_is_written(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(trace, "FOLDER", None)
    monkeypatch.chdir(tmp_path)
    trace.mark("put", 1)
    trace.dump("world_sim")
    assert list(tmp_path.iterdir()) == []


def test_tracing_is_off_unless_the_environment_asks() -> None:
    # the test session runs without COSIM_TRACE: every process's marks are skipped
    assert trace.TRACE is (trace.FOLDER is not None)
    assert not trace.TRACE
