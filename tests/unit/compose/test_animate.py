"""``cosim run --inprocess --animate``: one GIF frame per stride of episode frames."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from PIL import Image

from compose.cli.main import main
from compose.record.animate import stride_for

PAPER = str(Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml")


def test_animation_has_one_frame_per_stride_of_episode_frames(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gif = tmp_path / "ep.gif"
    code = main(["run", PAPER, "--inprocess", "--seed", "4", "--set", "obstacles.count=2",
                 "--animate", str(gif), "--animate-stride", "6"])
    printed = capsys.readouterr().out
    ticks = int(printed.split("ticks=")[1].split()[0])
    assert code == 0
    # Frames 0..ticks inclusive were recorded; every 6th is drawn.
    expected = math.ceil((ticks + 1) / 6)
    with Image.open(gif) as im:
        assert im.n_frames == expected
    assert f"({expected} frames of {ticks + 1})" in printed


def test_default_stride_keeps_long_episodes_within_150_frames() -> None:
    assert stride_for(81) == 1
    assert stride_for(150) == 1
    assert stride_for(151) == 2
    assert math.ceil(1000 / stride_for(1000)) <= 150


@pytest.mark.parametrize(("args", "message"), [
    (["--animate", "ep.png"], "write a .gif or an .mp4"),
    (["--animate", "ep.gif", "--animate-stride", "0"], "--animate-stride must be >= 1")])
def test_bad_animation_options_exit_2_before_the_episode(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
        message: str) -> None:
    args = [str(tmp_path / a) if a.startswith("ep.") else a for a in args]
    assert main(["run", PAPER, "--inprocess", *args]) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert "outcome=" not in captured.out
