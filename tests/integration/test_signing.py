"""MAVLink 2 signing against real attackers: an outside Zenoh session and a UDP peer.

Unsecured Zenoh lets anybody publish on ``ugv/mavlink/command`` with the planner's own
system/component ids. With the run's key (``cosim up`` makes one) world_sim obeys none
of it: unsigned frames, frames signed with another key and stamped far ahead, and the
planner's own signed frames played back. The verdict is the trajectory (the in-process
twin's, bit for bit) and world_sim's counts. On a ``--mavlink-out`` link given the key,
an unsigned ground-station command is refused and a signed one accepted.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from compose.run.launcher import up
from protocol.keys import RunKeys
from protocol.mavlink import ARM_DISARM, PLANNER_SYSTEM, MavlinkWriter
from protocol.shell.session import TransportOptions, zenoh_config
from protocol.shell.signing_key import new_key_file, read_key
from protocol.signing import Signing, signing_timestamp
from tests.integration.forgery import (
    FORGED_TICKS,
    PAPER,
    ROOT,
    reverse_setpoints,
    trajectory,
    twin_episode,
)
from tests.integration.outside import OutsideSession

pytestmark = pytest.mark.integration

WRONG_KEY_TICKS = range(0, 120, 4)
REPLAYED = 8
"""Overheard genuine frames played back each round (the newest)."""
ROUND = 0.1
"""Seconds between rounds: a flood as heavy as the inbox can take, not a load test."""
COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER
REPLY_WITHIN = 30.0
"""Deadline (s) for world_sim's answer on the UDP link (a readiness wait, not a limit)."""


class Forger(OutsideSession):
    """An outside Zenoh session sending, every round, reverse setpoints for every tick and
    a disarm with the planner's ids, unsigned and signed with a wrong key, and playing
    back every genuine command frame it overhears, at once and in every round."""

    def __init__(self, endpoint: str, keys: RunKeys) -> None:
        self.conf = zenoh_config(TransportOptions(listen=(), connect=(endpoint,)))
        self.keys = keys
        self.rounds = 0
        self.overheard: list[bytes] = []
        super().__init__()

    def _run(self) -> None:
        unsigned = MavlinkWriter(PLANNER_SYSTEM, COMPONENT)
        wrong = MavlinkWriter(PLANNER_SYSTEM, COMPONENT, Signing(bytes(32)), (1 << 48) - 10**6)
        with zenoh.open(self.conf) as session:
            def overhear(sample: zenoh.Sample) -> None:
                frame = sample.payload.to_bytes()
                self.overheard.append(frame)
                # played back at once too: a lockstep episode may be over before a round
                # comes (its frames are a few ms apart), and a replay after it proves nothing
                session.put(self.keys.ugv_command, frame)

            # the planner's genuine frames only, not this session's own forgeries
            sub = session.declare_subscriber(self.keys.ugv_command, overhear,
                                             allowed_origin=zenoh.Locality.REMOTE)
            while not self.stop.wait(ROUND):
                if not list(session.info.peers_zid()):
                    continue
                for tx, ticks in ((unsigned, FORGED_TICKS), (wrong, WRONG_KEY_TICKS)):
                    for frame in reverse_setpoints(tx, ticks):
                        session.put(self.keys.ugv_command, frame)
                    session.put(self.keys.ugv_command, tx.command_long(ARM_DISARM, (0.0,)))
                for frame in self.overheard[-REPLAYED:]:
                    session.put(self.keys.ugv_command, frame)
                self.rounds += 1
            sub.undeclare()


@pytest.fixture(scope="module")
def twin() -> Any:
    return twin_episode()


@pytest.mark.parametrize("sign", [True, False])
def test_signed_run_obeys_no_forged_setpoint_with_the_planners_ids(
        sign: bool, twin: Any, run_name: str, tmp_path: Path, free_port: int,
        show_logs: Callable[[Path], None], log_counts: Callable[[str], dict[str, int]]) -> None:
    show_logs(tmp_path)
    with Forger(f"tcp/127.0.0.1:{free_port}", RunKeys(run_name)) as forger:
        result = up(PAPER, run_name, status=None, log_dir=tmp_path, port=free_port, sign=sign)

    assert forger.rounds > 0
    assert not (tmp_path / "mavlink.key").exists()  # removed with the run
    world_log = (tmp_path / "world_sim.log").read_text()
    world = log_counts(world_log)
    if not sign:  # the control: the same attack drives an unsigned rover
        assert trajectory(result.collector.truths) != trajectory(twin.recording.truths)
        return
    assert result.outcome == twin.outcome
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
    assert world["setpoints"] == twin.ticks
    assert world["forged"] == world["lockstep_timeouts"] == world["dropped"] == 0
    assert world["inbox_overflows"] == 0
    assert world["unsigned"] >= len(FORGED_TICKS) + 1
    assert world["bad_signature"] >= len(WRONG_KEY_TICKS) + 1
    assert forger.overheard
    assert world["replayed"] >= 1
    refusals = [line for line in world_log.splitlines() if " refused " in line]
    assert {"refused unsigned frame", "refused bad_signature frame",
            "refused replayed frame"} <= {line.split(" (")[0].split(" WARNING ")[1]
                                          for line in refusals}
    assert 10 * len(refusals) < world["unsigned"] + world["bad_signature"]  # rate-limited


class Station:
    """A ground station on a UDP socket with stock pymavlink v2 objects: ``tx`` signs
    with the key, ``rx`` verifies what comes back and refuses unsigned frames."""

    def __init__(self, port: int, key: bytes) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(REPLY_WITHIN)
        self.address = ("127.0.0.1", port)
        self.tx = mavlink2.MAVLink(None, srcSystem=254, srcComponent=190)
        self.tx.signing.secret_key, self.tx.signing.sign_outgoing = key, True
        self.tx.signing.link_id, self.tx.signing.timestamp = 1, signing_timestamp(time.time())
        self.rx = mavlink2.MAVLink(None)
        self.rx.robust_parsing = True
        self.rx.signing.secret_key = key
        self.rx.signing.timestamp = signing_timestamp(time.time())

    def send(self, frame: bytes) -> None:
        self.sock.sendto(frame, self.address)

    def next_of(self, kind: str, system: int = 1) -> Any:
        """The next message ``kind`` from ``system`` (socket.timeout after REPLY_WITHIN)."""
        while True:
            data, _ = self.sock.recvfrom(65536)
            for msg in self.rx.parse_buffer(data) or []:
                if msg.get_type() == kind and msg.get_srcSystem() == system:
                    return msg


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def test_udp_link_with_a_key_refuses_unsigned_commands_and_obeys_signed(
        cosim: Any, tmp_path: Path) -> None:
    key_file = new_key_file(tmp_path / "gcs.key")
    port = free_udp_port()
    world = cosim.start("world_sim", "world_sim.process", [
        "--scenario", str(cosim.scenario_file(PAPER)), "--listen", "tcp/127.0.0.1:0",
        "--wait-for", "nobody_comes", "--mavlink-out", f"udpin:127.0.0.1:{port}",
        "--mavlink-key", str(key_file)])
    cosim.liveliness().wait_alive(["world_sim"], [world])
    gcs = Station(port, read_key(str(key_file)))
    plain = mavlink2.MAVLink(None, srcSystem=253, srcComponent=190)
    with gcs.sock:
        gcs.send(plain.command_long_encode(1, 1, ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                 .pack(plain))
        gcs.send(gcs.tx.command_long_encode(1, 1, ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                 .pack(gcs.tx))
        ack = gcs.next_of("COMMAND_ACK")
        armed = gcs.next_of("HEARTBEAT").base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED

    # the first ACK answers the signed ARM: the unsigned one from system 253 got none
    assert (ack.command, ack.result, ack.target_system) == (
        ARM_DISARM, mavlink2.MAV_RESULT_ACCEPTED, 254)
    assert armed
    assert gcs.rx.signing.goodsig_count > 0  # world_sim signs what the link sends
    assert gcs.rx.signing.badsig_count == gcs.rx.signing.reject_count == 0
    world.stop()
    counts = world.counts()
    assert counts["unsigned"] == 1
    assert counts["bad_signature"] == counts["replayed"] == 0
    log = world.log()
    assert "refused unsigned frame (1 so far): COMMAND_LONG from system 253" in log
    assert "commander is system 254 component 190" in log


@pytest.mark.parametrize("module", ["world_sim.process", "ugv_planner.process"])
@pytest.mark.parametrize(("content", "mode", "why"), [
    ("00" * 32, 0o644, "mode 0644 lets others read the key"),
    ("00" * 31, 0o600, "expected 32 bytes or 64 hex digits"),
])
def test_a_bad_key_file_is_refused_with_exit_2(module: str, content: str, mode: int,
                                               why: str, tmp_path: Path) -> None:
    key = tmp_path / "bad.key"
    key.write_text(content)
    key.chmod(mode)
    done = subprocess.run([sys.executable, "-m", module, "--scenario",
                           str(ROOT / "compose" / "scenarios" / "paper.toml"),
                           "--mavlink-key", str(key)], cwd=ROOT, capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert f"argument --mavlink-key: {key}: {why}" in done.stderr.splitlines()[-1]
