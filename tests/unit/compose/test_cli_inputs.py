"""Inputs of cosim's commands: shipped scenario names, --secure and certs folders,
--animate's ffmpeg, and the texts that must not carry experiment numbers."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from compose.cli.main import main
from compose.cli.up import ABOUT_SEED
from compose.run.shipped import find_scenario, shipped

ROOT = Path(__file__).resolve().parents[3]


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_every_name_cosim_scenarios_lists_is_a_scenario_argument(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    listed = [line.split()[0] for line in capsys.readouterr().out.splitlines()
              if line and not line.startswith(" ")]
    assert "paper" in listed
    assert {name: find_scenario(name) for name in listed} == {
        name: shipped()[name] for name in listed}


def test_up_takes_a_shipped_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a --record folder that does not exist is refused after the scenario has loaded
    assert main(["up", "paper", "--record", str(tmp_path / "no" / "run.mcap")]) == 2
    assert "--record: folder" in _one_line(capsys)


def test_run_takes_a_shipped_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "paper", "--inprocess"]) in (0, 3, 4)
    assert capsys.readouterr().out.startswith("outcome=")


def test_a_path_that_exists_wins_over_a_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    Path("paper").write_text("not = [toml")
    assert main(["run", "paper", "--inprocess"]) == 2
    assert "paper: not valid TOML" in _one_line(capsys)


@pytest.mark.parametrize("command", [["run"], ["up"], ["sweep"], ["demo", "--scenario"]])
def test_an_unknown_name_lists_the_shipped_ones(command: list[str],
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*command, "papr"]) == 2
    line = _one_line(capsys)
    assert "'papr': file not found, nor a shipped scenario (did you mean 'paper'?)" in line
    assert "shipped: " + ", ".join(shipped()) in line


def test_secure_refuses_a_missing_folder_and_creates_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    certs = tmp_path / "certs"
    assert main(["up", "paper", "--secure", str(certs), "--log-dir", str(tmp_path / "logs")]) == 2
    line = _one_line(capsys)
    assert f"--secure {certs}: no such folder" in line
    assert f"`cosim certs {certs}`" in line
    assert not certs.exists()
    assert not (tmp_path / "logs").exists()  # nothing started


def test_secure_refuses_a_folder_without_a_ca(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["up", "paper", "--secure", str(tmp_path)]) == 2
    line = _one_line(capsys)
    assert "not a `cosim certs` folder (no ca.pem)" in line
    assert list(tmp_path.iterdir()) == []


def test_certs_refuses_to_replace_a_ca_without_force(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["certs", str(tmp_path)]) == 0
    ca = (tmp_path / "ca.pem").read_bytes()
    capsys.readouterr()
    assert main(["certs", str(tmp_path)]) == 2
    assert "holds a CA already (ca.pem); --force replaces it" in _one_line(capsys)
    assert (tmp_path / "ca.pem").read_bytes() == ca
    assert main(["certs", str(tmp_path), "--force"]) == 0
    assert (tmp_path / "ca.pem").read_bytes() != ca


def test_an_mp4_without_ffmpeg_is_refused_before_the_episode(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # an empty PATH: no ffmpeg on it
    assert main(["run", "paper", "--inprocess", "--animate", str(tmp_path / "x.mp4")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # the episode did not run
    err = captured.err.strip().splitlines()
    assert len(err) == 1
    assert "an .mp4 needs ffmpeg on PATH" in err[0]


def test_texts_carry_no_experiment_numbers(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    assert not re.search(r"\bissue\b", capsys.readouterr().out, re.IGNORECASE)
    assert not re.search(r"\d\s*%|of \d+\b", ABOUT_SEED)
    assert "docs/results/" in ABOUT_SEED
