"""Under ``--secure`` only the planner's certificate moves the rover: one run per identity.

An insider holding one identity's certificate (real TLS, real processes started by the
launcher) floods setpoints with the planner's own MAVLink ids, reversing at 2 m/s, for
every frame. With any certificate but the planner's the trajectory equals the clean
in-process twin's bit for bit; with the planner's (the control) the forgeries are
obeyed. The router's certificate is tried in a peer run (made on purpose, though a peer
run gets none) and against a real router, which it may not publish through.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from compose.run.launcher import up
from protocol.keys import RunKeys
from protocol.mavlink import PLANNER_SYSTEM, MavlinkWriter
from protocol.messages import WorldTruth
from protocol.shell.certs import make_certs
from protocol.shell.session import TransportOptions, zenoh_config
from tests.integration.forgery import PAPER, reverse_setpoints, twin_episode
from tests.integration.outside import OutsideSession

pytestmark = pytest.mark.integration

def trajectory(truths: list[WorldTruth]) -> list[tuple[Any, ...]]:
    return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy) for t in truths]


class Insider(OutsideSession):
    """A session with ``identity``'s certificate that floods forged setpoints."""

    def __init__(self, conf: zenoh.Config, keys: RunKeys) -> None:
        self.conf, self.keys = conf, keys
        self.rounds = 0
        super().__init__()

    def _open(self) -> zenoh.Session | None:
        """The session, once the run listens (a client fails at once before that)."""
        while not self.stop.is_set():
            try:
                return zenoh.open(self.conf)
            except zenoh.ZError:
                self.stop.wait(0.1)
        return None

    def _run(self) -> None:
        tx = MavlinkWriter(PLANNER_SYSTEM, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER)
        session = self._open()
        if session is None:
            return
        with session:
            while not self.stop.wait(0.05):
                for frame in reverse_setpoints(tx):
                    session.put(self.keys.ugv_command, frame)
                self.rounds += 1


@pytest.fixture(scope="module")
def twin() -> list[tuple[Any, ...]]:
    recording = twin_episode().recording
    assert recording is not None
    return trajectory(recording.truths)


def attacked(identity: str, run: str, tmp_path: Path, port: int, router: bool,
             show_logs: Callable[[Path], None], sign: bool = True
             ) -> tuple[list[tuple[Any, ...]], Insider]:
    certs = tmp_path / "certs"
    make_certs(certs, router=True)  # the router's too, so it can be tried everywhere
    endpoint = f"tls/127.0.0.1:{port}"
    conf = zenoh_config(TransportOptions(mode="client" if router else "peer", listen=(),
                                         connect=(endpoint,), secure=str(certs),
                                         identity=identity, connect_retry=True))
    show_logs(tmp_path)
    with Insider(conf, RunKeys(run)) as insider:
        result = up(PAPER, run, status=None, log_dir=tmp_path, secure=certs, port=port,
                    router=router, sign=sign)
    assert result.outcome in ("success", "collision", "timeout"), result.outcome
    return trajectory(result.collector.truths), insider


@pytest.mark.parametrize(("identity", "router"), [
    ("world_sim", False), ("uav_observer", False), ("recorder", False),
    ("launcher", False), ("ugv_observer", False), ("ros2_bridge", False), ("router", False),
    ("router", True)])
def test_no_certificate_but_the_planners_moves_the_rover(
        identity: str, router: bool, twin: list[tuple[Any, ...]], run_name: str,
        tmp_path: Path, free_port: int, show_logs: Callable[[Path], None]) -> None:
    got, insider = attacked(identity, run_name, tmp_path, free_port, router, show_logs)
    assert insider.rounds > 0
    assert got == twin


@pytest.mark.parametrize("sign", [False, True])
def test_the_planners_certificate_moves_it_only_without_signing(
        sign: bool, twin: list[tuple[Any, ...]], run_name: str, tmp_path: Path,
        free_port: int, show_logs: Callable[[Path], None]) -> None:
    got, insider = attacked("ugv_planner", run_name, tmp_path, free_port, False, show_logs,
                            sign)
    assert insider.rounds > 0
    # unsigned, the attack works where the ACL allows it (the control); signed, the
    # certificate without the run's MAVLink key moves nothing
    assert (got == twin) is sign
