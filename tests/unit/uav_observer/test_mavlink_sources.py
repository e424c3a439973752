"""Real MAVLink pose sources: one vehicle out of several, silent links, bad URLs."""

from __future__ import annotations

import logging
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from protocol.errors import CosimError
from protocol.mavlink import MavlinkWriter
from protocol.messages import VehicleState
from protocol.shell.silence import LinkSilence
from uav_observer.shell.mavlink_sources import MavlinkLinkSource, TlogUavSource

ROOT = Path(__file__).resolve().parents[3]


def two_vehicle_tlog(path: Path) -> None:
    """A tlog with a rover (system 1, at y = 0) and a drone (system 2, at y = 5) interleaved,
    stamped 0.1 s apart."""
    rover, drone = MavlinkWriter(1, 1), MavlinkWriter(2, 1)
    with path.open("wb") as f:
        for k in range(20):
            t = 0.1 * k
            for tx, y in ((rover, 0.0), (drone, 5.0)):
                state = VehicleState(float(k), y, -10.0 * (tx is drone), 1.0, 0.0, 0.0, 0.0)
                frame = tx.local_position(state, t)
                f.write(struct.pack(">Q", (1_700_000_000_000_000 + round(t * 1e6)) & ~3) + frame)


@pytest.mark.parametrize(("system", "y"), [(None, 0.0), (1, 0.0), (2, 5.0)])
def test_tlog_source_system_picks_one_vehicle(tmp_path: Path, system: int | None,
                                              y: float) -> None:
    """Default: the first system with a position (here the rover); else the one asked for."""
    path = tmp_path / "run.tlog"
    two_vehicle_tlog(path)
    replay = TlogUavSource(path, source_system=system)
    assert len(replay.poses) == 20
    assert {p.y for p in replay.poses} == {y}
    assert replay.duration == pytest.approx(1.9)  # 20 poses 0.1 s apart, not 40 at 0.05


def test_tlog_of_an_absent_system_is_one_error(tmp_path: Path) -> None:
    path = tmp_path / "run.tlog"
    two_vehicle_tlog(path)
    with pytest.raises(CosimError, match="no LOCAL_POSITION_NED"):
        TlogUavSource(path, source_system=7)


def test_link_silence_warns_after_2_s_then_every_5(caplog: pytest.LogCaptureFixture) -> None:
    now = [0.0]
    silence = LinkSilence("--uav-link x", logging.getLogger("t"), clock=lambda: now[0])
    warned = []
    for step in range(140):  # 14 s in 0.1 s steps
        now[0] = step * 0.1
        with caplog.at_level(logging.WARNING):
            caplog.clear()
            silence.check()
            if caplog.records:
                warned.append(round(now[0], 1))
    assert warned == [2.0, 7.0, 12.0]
    silence.heard()
    now[0] = 20.0
    assert silence.check() is False


def test_uav_link_with_a_bad_url_is_one_error() -> None:
    with pytest.raises(CosimError, match="unknown MAVLink link scheme"):
        MavlinkLinkSource("udpinn:0.0.0.0:14550")


@pytest.mark.parametrize(("module", "flag"), [("uav_observer.process", "--uav-link"),
                                               ("ugv_planner.process", "--vehicle-link"),
                                               ("world_sim.process", "--mavlink-out")])
def test_a_bad_link_url_is_one_line_and_exit_2_before_zenoh(module: str, flag: str) -> None:
    """No Zenoh session, no scenario wait: the process refuses the URL at once."""
    args = ["--scenario", str(ROOT / "compose" / "scenarios" / "paper.toml")]
    run = subprocess.run([sys.executable, "-m", module, *args, flag, "udp:127.0.0.1:99999"],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert run.returncode == 2
    lines = (run.stdout + run.stderr).strip().splitlines()
    assert len(lines) == 1, lines
    assert "port in 1-65535" in lines[0]
