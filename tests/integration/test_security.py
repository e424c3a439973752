"""A real outside Zenoh session attacks live lockstep missions started by the launcher.

The intruder floods forged commands (with the planner's MAVLink ids, and with another
system's), disarms, phantom tracks, far-future telemetry or 8 MiB payloads. The
outcome that matters is the trajectory: it must equal the in-process twin's, bit for
bit, and the processes' counts must say where the forgeries went.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from compose.run.launcher import UpResult, up
from protocol.codec import decode, encode
from protocol.keys import RunKeys
from protocol.mavlink import ARM_DISARM, PLANNER_SYSTEM, UGV_SYSTEM, MavlinkWriter
from protocol.messages import Track, TrackList, VehicleState, WorldTruth
from protocol.scenario import Scenario
from protocol.shell.certs import make_certs
from protocol.shell.identity import Identity
from protocol.shell.session import TransportOptions, zenoh_config
from tests.integration.forgery import (
    DT,
    FORGED_TICKS,
    PAPER,
    reverse_setpoints,
    trajectory,
    twin_episode,
)
from tests.integration.outside import OutsideSession

pytestmark = pytest.mark.integration

BIG = 8 * 1024 * 1024
RSS_BOUND_MIB = 384
"""Peak resident memory (MiB) of each process under the 8 MiB flood. A clean run peaks at
142-150; Zenoh reassembles each 8 MiB message before the inbox drops it, so payloads in
flight add to that: 136-206 MiB measured on a quiet machine, 261-281 in full-suite runs
on a loaded one (slower receivers hold more rounds of the flood at once). Before the
bounds, one payload cost ~300 MiB per receiver and a flood grew without limit."""


class Intruder(OutsideSession):
    """An outside Zenoh session that runs ``attack(session, keys, frames)`` rounds until
    stopped, every 50 ms, or with ``per_truth`` at each truth as it arrives.

    ``per_truth`` is for an attack timed to a frame (``frames >= k``): a lockstep episode
    runs ~1,000 frames/s, so on a loaded machine the 50 ms rounds saw frame 10 and the next
    frame 75 of a 90-frame mission, or the end. Its rounds run on this thread, never in the
    subscriber's callback (a long attack there would stall the session's receiving).
    """

    def __init__(self, conf: zenoh.Config, keys: RunKeys,
                 attack: Callable[[zenoh.Session, RunKeys, int], None],
                 tokens: tuple[str, ...] = (), per_truth: bool = False) -> None:
        super().__init__()
        self.conf, self.keys, self.attack, self.tokens = conf, keys, attack, tokens
        self.rounds_linked = 0
        """Attack rounds sent while the session had a link to at least one process."""
        self.frames_seen = 0
        self.per_truth = per_truth
        self._truth = threading.Event()
        """Set by each truth (``per_truth``): a round waits for it, 50 ms at most."""

    def _on_truth(self, sample: zenoh.Sample) -> None:
        self.frames_seen = decode(sample.payload.to_bytes(), WorldTruth).tick + 1
        if self.per_truth:
            self._truth.set()

    def _run(self) -> None:
        with zenoh.open(self.conf) as session:
            sub = session.declare_subscriber(self.keys.world_truth, self._on_truth)
            tokens = [session.liveliness().declare_token(t) for t in self.tokens]
            while not self.stop.is_set():
                self._truth.wait(0.05)
                self._truth.clear()
                if not self.stop.is_set() and list(session.info.peers_zid()):
                    self.attack(session, self.keys, self.frames_seen)
                    self.rounds_linked += 1
            for token in tokens:
                token.undeclare()
            sub.undeclare()


def forge_commands(system: int, component: int) -> Callable[[zenoh.Session, RunKeys, int], None]:
    """Setpoints (reverse at 2 m/s) for every tick, plus a disarm, from ``system``."""
    tx = MavlinkWriter(system, component)

    def attack(session: zenoh.Session, keys: RunKeys, _frames: int) -> None:
        for frame in reverse_setpoints(tx):
            session.put(keys.ugv_command, frame)
        session.put(keys.ugv_command, tx.command_long(ARM_DISARM, (0.0,)))

    return attack


def forge_everything(session: zenoh.Session, keys: RunKeys, frames: int) -> None:
    """The planner's commands and a disarm, phantom tracks, far-future telemetry."""
    forge_commands(PLANNER_SYSTEM, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER)(session, keys, frames)
    phantom = Track(99, 2.0, 2.0, 0.0, 0.0, tuple(0.0 for _ in range(16)), 1.0)
    for tick in FORGED_TICKS:
        session.put(keys.uav_tracks, encode(TrackList(tick, tick * DT, 0, (phantom,))))
    forge_future_telemetry(session, keys, frames)


def forge_future_telemetry(session: zenoh.Session, keys: RunKeys, _frames: int) -> None:
    """LOCAL_POSITION_NED from the UGV's own ids, stamped a day ahead."""
    tx = MavlinkWriter(UGV_SYSTEM, 1)
    session.put(keys.ugv_telemetry, tx.local_position(VehicleState(5.0, 5.0), 86_400.0))


FLOOD_ROUNDS = 2
"""Rounds of the 8 MiB flood (56 MiB each): a fixed amount, so the test measures the same
flood however early in the episode the intruder links."""


def flood_big(rounds: int = FLOOD_ROUNDS) -> Callable[[zenoh.Session, RunKeys, int], None]:
    """8 MiB on every key of the run, once per round after frame 5, ``rounds`` times."""
    sent = 0

    def attack(session: zenoh.Session, keys: RunKeys, frames: int) -> None:
        nonlocal sent
        if frames < 5 or sent >= rounds:
            return
        sent += 1
        big = bytes(BIG)
        # world_sim's one inbound key first: a round of 56 MiB takes a while, and each
        # process must get its share before the short episode ends
        for key in (keys.ugv_command, keys.world_truth, keys.uav_tracks, keys.uav_mavlink,
                    keys.ugv_telemetry, keys.world_events, keys.ugv_plan):
            # BLOCK: the flood must reach every process, not be dropped by a congested sender
            session.put(key, big, congestion_control=zenoh.CongestionControl.BLOCK)

    return attack


def plain(endpoint: str) -> zenoh.Config:
    return zenoh_config(TransportOptions(listen=(), connect=(endpoint,)))


@pytest.fixture
def twin() -> Any:
    return twin_episode()


INTRUDER = "intruder"
"""The liveliness name an unsecured intruder declares, which frame 0 then waits for: the
short lockstep episode cannot end before the intruder has a link (on a loaded machine it
did, and the attack never ran)."""


def launch(run: str, tmp_path: Path, show_logs: Callable[[Path], None], port: int,
           secure: Path | None = None, scenario: Scenario = PAPER, sign: bool = True,
           linked: bool = False) -> UpResult:
    """The run; ``linked``: frame 0 waits for the unsecured intruder (``plain_intruder``)."""
    show_logs(tmp_path)
    return up(scenario, run, status=None, log_dir=tmp_path, secure=secure, port=port,
              sign=sign, also_wait=(INTRUDER,) if linked else ())


def plain_intruder(endpoint: str, keys: RunKeys,
                   attack: Callable[[zenoh.Session, RunKeys, int], None],
                   per_truth: bool = False) -> Intruder:
    """An unsecured intruder whose liveliness token frame 0 waits for (``linked=True``)."""
    return Intruder(plain(endpoint), keys, attack, tokens=(keys.alive(INTRUDER),),
                    per_truth=per_truth)


def counts(tmp_path: Path, name: str, log_counts: Callable[[str], dict[str, int]]
           ) -> dict[str, int]:
    return log_counts((tmp_path / f"{name}.log").read_text())


def test_secure_run_delivers_nothing_forged(
        twin: Any, run_name: str, tmp_path: Path, free_port: int,
        show_logs: Callable[[Path], None], log_counts: Callable[[str], dict[str, int]]) -> None:
    certs = tmp_path / "certs"
    make_certs(certs)
    keys, endpoint = RunKeys(run_name), f"tls/127.0.0.1:{free_port}"
    # An identity of the run without put rights (the recorder's key), and no key at all.
    insider = zenoh_config(TransportOptions(listen=(), connect=(endpoint,), secure=str(certs),
                                            identity="recorder"))
    stranger = plain(endpoint)
    stranger.insert_json5("transport/link/tls/root_ca_certificate",
                          json.dumps(str(certs / "ca.pem")))
    # An older world_sim's identity token would make the real one exit 2 as an impostor.
    claims = (Identity(1, "0" * 32, "f" * 16).key(keys), keys.alive("ugv_planner"))
    with (Intruder(insider, keys, forge_everything, claims) as linked,
          Intruder(stranger, keys, forge_everything) as outside):
        result = launch(run_name, tmp_path, show_logs, free_port, secure=certs)

    assert linked.rounds_linked > 0  # it was in, and listening
    assert linked.frames_seen > 0
    assert outside.rounds_linked == 0  # mTLS let it nowhere
    assert outside.frames_seen == 0
    assert result.outcome == twin.outcome
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
    world = counts(tmp_path, "world_sim", log_counts)
    planner = counts(tmp_path, "ugv_planner", log_counts)
    assert world["forged"] == world["dropped"] == world["lockstep_timeouts"] == 0
    assert world["setpoints"] == twin.ticks
    assert planner["foreign_tracks"] == planner["time_jumps"] == planner["rearms"] == 0
    assert planner["dropped"] == planner["foreign_telemetry"] == 0


def test_unsecured_commands_from_another_system_are_dropped(
        twin: Any, run_name: str, tmp_path: Path, free_port: int,
        show_logs: Callable[[Path], None], log_counts: Callable[[str], dict[str, int]]) -> None:
    keys, endpoint = RunKeys(run_name), f"tcp/127.0.0.1:{free_port}"
    # unsigned, so the commander rule is what refuses them (signed, the signature check
    # would, first: tests/integration/test_signing.py)
    with plain_intruder(endpoint, keys, forge_commands(42, 1)) as intruder:
        result = launch(run_name, tmp_path, show_logs, free_port, sign=False,
                        linked=True)

    assert intruder.rounds_linked > 0
    world = counts(tmp_path, "world_sim", log_counts)
    assert world["forged"] >= len(FORGED_TICKS)
    assert world["setpoints"] == twin.ticks
    assert world["lockstep_timeouts"] == 0
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
    assert "dropped SET_POSITION_TARGET_LOCAL_NED from system 42" in (
        tmp_path / "world_sim.log").read_text()


def test_future_stamped_telemetry_does_not_freeze_the_planner(
        twin: Any, run_name: str, tmp_path: Path, free_port: int,
        show_logs: Callable[[Path], None], log_counts: Callable[[str], dict[str, int]]) -> None:
    keys, endpoint = RunKeys(run_name), f"tcp/127.0.0.1:{free_port}"

    def mid_run(session: zenoh.Session, keys: RunKeys, frames: int) -> None:
        if frames >= 5:
            forge_future_telemetry(session, keys, frames)

    with plain_intruder(endpoint, keys, mid_run, per_truth=True) as intruder:
        result = launch(run_name, tmp_path, show_logs, free_port, linked=True)

    assert intruder.rounds_linked > 0
    planner = counts(tmp_path, "ugv_planner", log_counts)
    # a day ahead is a jump lockstep's clock cannot make: the plausibility check's
    assert planner["implausible_telemetry"] > 0
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
    assert sum(p.case == -1 for p in result.collector.plans) == 0  # never a failsafe stop


def test_8_mib_payloads_on_every_key_change_nothing(
        twin: Any, run_name: str, tmp_path: Path, free_port: int,
        show_logs: Callable[[Path], None], log_counts: Callable[[str], dict[str, int]]) -> None:
    keys, endpoint = RunKeys(run_name), f"tcp/127.0.0.1:{free_port}"
    with plain_intruder(endpoint, keys, flood_big(), per_truth=True) as intruder:
        result = launch(run_name, tmp_path, show_logs, free_port, linked=True)

    assert intruder.rounds_linked > 0
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)
    world = counts(tmp_path, "world_sim", log_counts)
    planner = counts(tmp_path, "ugv_planner", log_counts)
    observer = counts(tmp_path, "uav_observer", log_counts)
    for c in (world, planner, observer):
        assert c["oversized"] > 0
    assert world["lockstep_timeouts"] == 0
    for name, c in (("world_sim", world), ("ugv_planner", planner), ("uav_observer", observer)):
        assert c["peak_rss_mib"] <= RSS_BOUND_MIB, name


def test_unsecured_phantom_tracks_from_another_publisher_are_dropped(
        twin: Any, run_name: str, tmp_path: Path, free_port: int,
        show_logs: Callable[[Path], None], log_counts: Callable[[str], dict[str, int]]) -> None:
    keys, endpoint = RunKeys(run_name), f"tcp/127.0.0.1:{free_port}"
    phantom = Track(99, 2.0, 2.0, 0.0, 0.0, tuple(0.0 for _ in range(16)), 1.0)

    def tracks(session: zenoh.Session, keys: RunKeys, _frames: int) -> None:
        for tick in FORGED_TICKS:
            session.put(keys.uav_tracks, encode(TrackList(tick, tick * DT, 0, (phantom,))))

    with plain_intruder(endpoint, keys, tracks) as intruder:
        result = launch(run_name, tmp_path, show_logs, free_port, linked=True)

    assert intruder.rounds_linked > 0
    assert counts(tmp_path, "ugv_planner", log_counts)["foreign_tracks"] >= len(FORGED_TICKS)
    assert trajectory(result.collector.truths) == trajectory(twin.recording.truths)


def test_unsecured_the_planner_re_arms_after_a_forged_disarm(
        run_name: str, tmp_path: Path, free_port: int,
        show_logs: Callable[[Path], None], log_counts: Callable[[str], dict[str, int]]) -> None:
    keys, endpoint = RunKeys(run_name), f"tcp/127.0.0.1:{free_port}"
    # The planner's own ids, unsigned: the one forgery an autopilot without the run's
    # signing key cannot tell (signing and --secure can; tests/integration/test_signing.py).
    tx = MavlinkWriter(PLANNER_SYSTEM, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER)
    sent: list[int] = []

    def disarm_once(session: zenoh.Session, keys: RunKeys, frames: int) -> None:
        if frames >= 10 and not sent:
            session.put(keys.ugv_command, tx.command_long(ARM_DISARM, (0.0,)))
            sent.append(frames)

    # woken by each truth, the disarm goes at frame 10 (10-23 on a loaded machine); from the
    # 50 ms rounds it landed at frame 75 of 90, too late to see the mission go on after it
    with plain_intruder(endpoint, keys, disarm_once, per_truth=True):
        result = launch(run_name, tmp_path, show_logs, free_port, sign=False,
                        linked=True)

    assert sent
    world_log = (tmp_path / "world_sim.log").read_text()
    assert world_log.index(" disarmed") < world_log.rindex(" armed")
    assert counts(tmp_path, "ugv_planner", log_counts)["rearms"] >= 1
    assert result.outcome in ("success", "collision")  # the mission went on to its end
    assert result.collector.truths[-1].tick > sent[0] + 20
