"""Bad inputs to cosim are one line on stderr and exit 2, never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from compose.cli.main import main


def test_an_os_error_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["certs", str(blocker / "certs")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("cosim certs: error: ")
    assert str(blocker) in err[0]


def test_a_missing_recording_is_one_line(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(tmp_path / "none.mcap")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"cosim replay: error: {tmp_path / 'none.mcap'}: no such file")


def test_up_refuses_a_left_over_vehicle_tlog_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The recorder writes run-uav.tlog beside run.tlog: a left-over one is refused up front."""
    (tmp_path / "run-uav.tlog").write_bytes(b"")
    scenario = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"
    assert main(["up", str(scenario), "--record", str(tmp_path / "run.mcap")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "run-uav.tlog exists" in err[0]


@pytest.mark.parametrize(("cpu", "says"), [("9999", "--cpu 9999: not a CPU this process may use"),
                                           ("fast", "--cpu: expected auto, none or a CPU")])
def test_up_refuses_a_bad_cpu_in_one_line_before_anything_starts(
        cpu: str, says: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["up", "compose/scenarios/paper.toml", "--cpu", cpu]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert says in err[0]


def test_up_placement_maps_the_flags_onto_the_launcher() -> None:
    import argparse
    import os

    from compose.cli.up import placement

    def flags(transport: str, cpu: str) -> dict[str, object]:
        return placement(argparse.Namespace(transport=transport, cpu=cpu))

    assert flags("auto", "auto") == {"lowlatency": None, "cpu": "auto"}
    assert flags("default", "none") == {"lowlatency": False, "cpu": None}
    first = min(os.sched_getaffinity(0))
    assert flags("lowlatency", str(first)) == {"lowlatency": True, "cpu": first}


def test_up_maps_sockets_onto_the_run_and_a_fleet_refuses_unix_sockets(
        capsys: pytest.CaptureFixture[str]) -> None:
    from compose.cli.main import build_parser
    from compose.cli.up import options_of

    parser = build_parser("up")
    for kind in ("auto", "unix", "tcp"):
        args = parser.parse_args(["up", "compose/scenarios/paper.toml", "--sockets", kind])
        assert options_of(args).sockets == kind
    assert main(["up", "compose/scenarios/fleet.toml", "--sockets", "unix"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cosim up: error: --sockets unix: a fleet's processes talk over TCP "
                   "(docs/guide/fleet.md)"]
