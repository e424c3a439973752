"""cosim sweep refuses, in one line and before it touches anything, what would lose work."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.cli.main import main
from compose.study.sweep import Grid, run_sweep
from protocol.errors import ScenarioError
from protocol.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]
PAPER = str(ROOT / "compose" / "scenarios" / "paper.toml")


def sweep(out: Path, *extra: str) -> int:
    return main(["sweep", PAPER, "--trials", "2", "--workers", "1", "--no-progress",
                 "--out", str(out), *extra])


def test_an_existing_sweep_is_refused_without_resume_or_overwrite(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s"
    assert sweep(out, "--obstacles", "1,2") == 0
    before = (out / "episodes.csv").read_bytes()
    capsys.readouterr()
    assert sweep(out, "--obstacles", "1,2", "--set", "planner.speed=1.5") == 2
    err = capsys.readouterr().err.strip()
    assert "--resume" in err
    assert "--overwrite" in err
    assert len(err.splitlines()) == 1
    assert (out / "episodes.csv").read_bytes() == before
    assert sweep(out, "--obstacles", "1,2", "--set", "planner.speed=1.5", "--overwrite") == 0
    assert (out / "episodes.csv").read_bytes() != before


def test_resume_with_another_grid_keeps_the_stored_episodes(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s"
    assert sweep(out, "--obstacles", "1,2") == 0
    before = (out / "episodes.csv").read_bytes()
    for other in (["--obstacles", "1,3"], ["--obstacles", "1,2", "--fix", "planner.speed=1.5"]):
        capsys.readouterr()
        assert sweep(out, *other, "--resume") == 2
        assert "--resume" in capsys.readouterr().err
        assert (out / "episodes.csv").read_bytes() == before
    # more trials of the same sweep is what --resume is for
    assert main(["sweep", PAPER, "--trials", "3", "--workers", "1", "--no-progress",
                 "--out", str(out), "--obstacles", "1,2", "--resume"]) == 0
    assert (out / "episodes.csv").read_bytes().startswith(before.splitlines()[0])


def test_resume_refuses_stored_episodes_outside_the_grid(tmp_path: Path) -> None:
    base = load_scenario(PAPER)
    run_sweep(base, Grid((("obstacles.count", (1, 2)),)), 2, tmp_path, workers=1)
    (tmp_path / "sweep.json").unlink()  # a folder from before sweep.json: rows are checked
    with pytest.raises(ScenarioError, match="2 of the 4 episodes"):
        run_sweep(base, Grid((("obstacles.count", (1, 3)),)), 2, tmp_path, workers=1,
                  resume=True)


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_workers_below_one_are_refused(tmp_path: Path, workers: str,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert sweep(tmp_path / "s", "--obstacles", "1", "--workers", workers) == 2
    assert "--workers" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_a_failed_validation_leaves_no_folder(tmp_path: Path) -> None:
    assert sweep(tmp_path / "s", "--set", "planner.speed=1,-1") == 2
    assert sweep(tmp_path / "t", "--set", "links.tracks.loss=0.5,1.5") == 2
    assert not (tmp_path / "s").exists()
    assert not (tmp_path / "t").exists()


def test_link_counters_appear_only_when_a_link_is_imperfect(tmp_path: Path) -> None:
    base = with_overrides(load_scenario(PAPER), {"obstacles.count": 3})
    plain = run_sweep(base, Grid((("planner.speed", (2.0,)),)), 2, tmp_path / "a", workers=1)
    lossy = run_sweep(base, Grid((("links.tracks.loss", (0.0, 0.3)),)), 2, tmp_path / "b",
                      workers=1)
    assert not any(k.startswith("links_") for k in plain[0])
    assert [r["links_tracks_lost"] for r in lossy[:2]] == ["0", "0"]
    assert sum(int(r["links_tracks_lost"]) for r in lossy[2:]) > 0


def test_resume_accepts_a_folder_from_before_a_new_field_at_its_default(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    out = tmp_path / "s"
    assert sweep(out, "--obstacles", "1") == 0
    stored = json.loads((out / "sweep.json").read_text())
    # a sweep started before [planner] had wait_while_blind: stored without it
    assert stored["scenario"]["planner"].pop("wait_while_blind") is False
    (out / "sweep.json").write_text(json.dumps(stored))
    assert main(["sweep", PAPER, "--trials", "3", "--workers", "1", "--no-progress",
                 "--out", str(out), "--obstacles", "1", "--resume"]) == 0
    # a stored value that differs from today's is still another sweep
    stored["scenario"]["planner"]["speed"] = 1.25
    (out / "sweep.json").write_text(json.dumps(stored))
    capsys.readouterr()
    assert main(["sweep", PAPER, "--trials", "3", "--workers", "1", "--no-progress",
                 "--out", str(out), "--obstacles", "1", "--resume"]) == 2
    assert "another scenario" in capsys.readouterr().err
