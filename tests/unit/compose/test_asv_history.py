"""The asv history readers: results -> rows, and a > 20 % step found on its commit."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[3] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

from asv_history import read, regressions, write_steps  # noqa: E402


def _commit(ref: str) -> str:
    return subprocess.run(["git", "-C", str(BENCHMARKS), "rev-parse", ref], check=True,
                          capture_output=True, text=True).stdout.strip()


@pytest.fixture
def results(tmp_path: Path) -> tuple[Path, str, str]:
    old, new = _commit("bdd2bd0~1"), _commit("bdd2bd0")
    (tmp_path / "benchmarks.json").write_text(json.dumps({
        "cosim.Lockstep.track_frames_per_s": {"unit": "frames/s"},
        "cosim.Codec.time_decode": {"unit": "seconds"}, "version": 2}))
    machine = tmp_path / "box"
    machine.mkdir()
    (machine / "machine.json").write_text("{}")
    params = [["'WorldTruth'", "'TrackList'"], ["10"]]
    for commit, rate, times in ((old, 1000.0, [1e-5, 2e-5]), (new, 700.0, [1.1e-5, 1.5e-5])):
        (machine / f"{commit[:8]}-env.json").write_text(json.dumps({
            "commit_hash": commit, "date": 0, "result_columns": ["result", "params"],
            "results": {"cosim.Lockstep.track_frames_per_s": [[rate], []],
                        "cosim.Codec.time_decode": [times, params]}}))
    return tmp_path, old, new


def test_rows_carry_each_parameter_and_times_in_us(results: tuple[Path, str, str]) -> None:
    folder, old, new = results
    rows = read(folder, "bdd2bd0")
    assert [r.commit for r in rows][:3] == [old] * 3
    decode = {r.params: r.value for r in rows if r.commit == old and "Codec" in r.benchmark}
    assert decode == {"WorldTruth, 10": pytest.approx(10.0), "TrackList, 10": pytest.approx(20.0)}


def test_a_rate_that_falls_by_30_percent_is_the_only_step(results: tuple[Path, str, str],
                                                          tmp_path: Path) -> None:
    folder, old, new = results
    rows = read(folder, "bdd2bd0")
    found = regressions(rows, old, new, 0.2)
    assert [(b.benchmark, round(worse, 3)) for _, b, worse in found] == [
        ("cosim.Lockstep.track_frames_per_s", round(1000 / 700 - 1, 3))]
    assert write_steps(rows, tmp_path / "steps.csv", 0.2) == 1
    assert write_steps(rows, tmp_path / "steps.csv", 0.5) == 0


def test_the_script_exits_1_on_a_regression_and_2_on_a_bad_commit(
        results: tuple[Path, str, str]) -> None:
    folder, old, new = results
    script = [sys.executable, str(BENCHMARKS / "asv_regressions.py"), "--results", str(folder)]
    done = subprocess.run([*script, old, new], capture_output=True, text=True, check=False)
    assert done.returncode == 1
    assert "Lockstep.track_frames_per_s: 1000 -> 700 frames/s (+43% worse)" in done.stdout
    bad = subprocess.run([*script, old, "no-such-commit"], capture_output=True, text=True,
                         check=False)
    assert bad.returncode == 2
    assert bad.stderr.strip() == "commit: 'no-such-commit' is not a commit of this repository"
