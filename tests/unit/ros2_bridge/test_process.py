"""Bad flags of cosim-ros2 and of cosim up's ROS 2 options: one line, exit status 2."""

from pathlib import Path

import pytest

from compose.cli.main import main as cosim
from protocol.errors import ExitCode
from ros2_bridge.process import main, parse_domain

PAPER = str(Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml")


@pytest.mark.parametrize("text", ["-1", "233", "zero"])
def test_a_domain_outside_the_rtps_range_is_refused(text: str) -> None:
    with pytest.raises(ValueError, match="domain|0..232"):
        parse_domain(text)
    assert parse_domain("232") == 232


def test_cosim_ros2_refuses_a_bad_domain_with_status_2(capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--domain", "999"])
    assert exit_.value.code == ExitCode.BAD_INPUT
    assert "--domain: 999 is outside 0..232" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "says"), [
    (["--commander", "ros2"], "--commander ros2 needs --ros2"),
    (["--ros2", "500"], "--ros2 500 is outside 0..232"),
])
def test_cosim_up_refuses_bad_ros2_options_before_starting(
        argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cosim(["up", PAPER, *argv]) == ExitCode.BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert says in err[0]
