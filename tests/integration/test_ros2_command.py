"""The ROS 2 bridge as the UGV's commander: signed, secured, and pacing lockstep.

A plain Cyclone DDS participant stands in for a ROS 2 controller; it declares the few
ROS 2 types it needs itself (ros2_types.py, from the ``.msg`` definitions), as
test_ros2.py's node does.
Discovery is pinned to loopback without multicast, each test on its own DDS domain.
"""

# no ``from __future__ import annotations``: cyclonedds resolves field types at run time

import math
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from pymavlink.dialects.v20 import common as mavlink2

from compose.run.launcher import up
from protocol.keys import RunKeys
from protocol.mavlink import PLANNER_SYSTEM, MavlinkWriter
from protocol.messages import VelocityCommand, WorldTruth
from protocol.scenario import load_scenario, with_overrides
from protocol.shell.certs import make_certs
from protocol.shell.session import TransportOptions, zenoh_config
from ros2_bridge.topics import PUBLISHED
from tests.integration.outside import OutsideSession
from tests.integration.ros2_types import (
    RELIABLE,
    Header,
    Time,
    Twist,
    TwistStamped,
    Vector3,
    loopback_domain,
)

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
# no obstacles, the goal far off: the run ends on its timeout (4.2 s, 42 frames)
OPEN = with_overrides(PAPER, {"obstacles.count": 0, "map.timeout_per_metre": 0.3})
DT = PAPER.map.dt
BRIDGE = (PLANNER_SYSTEM, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER2)
MATCHED = ("/clock", "/tf", "/ugv/odom", "/uav/pose", "/uav/tracks")
"""The topics the bridge's --wait-readers counts readers on."""


@pytest.fixture
def domain(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> int:
    """A DDS domain of this test's own, discovered on loopback only."""
    return loopback_domain(tmp_path, monkeypatch)


def trajectory(truths: list[WorldTruth]) -> list[tuple[Any, ...]]:
    return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy, t.ugv.yaw) for t in truths]


def moved(truths: list[WorldTruth]) -> float:
    first, last = truths[0].ugv, truths[-1].ugv
    return math.hypot(last.x - first.x, last.y - first.y)


class Controller:
    """A use_sim_time controller whose whole /cmd_vel script is stamped in simulation time
    and sent before the run starts: it writes the script, waits until the bridge has it,
    and only then declares the readers the bridge's ``--wait-readers 1`` waits for."""

    def __init__(self, domain: int, script: list[TwistStamped]) -> None:
        self.participant = DomainParticipant(domain)
        self.script = script
        self.sent = threading.Event()
        self.readers: list[DataReader[Any]] = []
        self._writer = DataWriter(
            self.participant, Topic(self.participant, "rt/cmd_vel", TwistStamped),
            qos=Qos(RELIABLE, Policy.History.KeepLast(len(script))))
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> "Controller":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.sent.set()
        self._thread.join(30.0)

    def _run(self) -> None:
        while not self._writer.get_matched_subscriptions():
            if self.sent.wait(0.01):
                return
        for twist in self.script:
            self._writer.write(twist)
        self._writer.wait_for_acks(10_000_000_000)  # in the bridge's reader history
        self.sent.set()
        # readers only to let frame 0 go (what they read is test_ros2.py's business), so
        # of the bridge's own types
        for name in MATCHED:
            topic = PUBLISHED[name]
            self.readers.append(DataReader(self.participant,
                                           Topic(self.participant, topic.dds, topic.type)))


def script() -> list[TwistStamped]:
    """1 m/s forward, turning right for 0.3 s and straight for 0.3 s in turn, to 2.7 s
    (held 0.5 s more); ten twists, a ROS 2 reader's default history."""
    twists = []
    for k in range(10):
        ns = k * 300_000_000
        twists.append(TwistStamped(
            header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9)),
            twist=Twist(linear=Vector3(x=1.0),
                        angular=Vector3(z=-0.6 if k % 2 == 0 else 0.0))))
    return twists


def scripted_run(domain: int, run: str, logs: Path, show_logs: Callable[[Path], None]
                 ) -> list[WorldTruth]:
    show_logs(logs)
    with Controller(domain, script()) as controller:
        # world_sim at 50x wall time would outrun the bridge if it did not wait for it
        scenario = with_overrides(OPEN, {"timing.speed_factor": 50.0})
        result = up(scenario, run, status=None, log_dir=logs, planner=False,
                    ros2=["--domain", str(domain), "--command", "--wait-readers", "1"])
        assert controller.sent.is_set()
    assert result.outcome == "timeout"
    return result.collector.truths


def test_lockstep_runs_with_one_cmd_vel_script_follow_one_trajectory(
        domain: int, run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    first = scripted_run(domain, run_name, tmp_path / "a", show_logs)
    second = scripted_run(domain, run_name + "b", tmp_path / "b", show_logs)

    assert trajectory(first) == trajectory(second)
    assert moved(first) >= 1.0
    assert first[-1].ugv.yaw > first[0].ugv.yaw + 0.3  # the right turns (NED yaw grows)
    assert (first[-1].ugv.vx, first[-1].ugv.vy) == (0.0, 0.0)  # the script's hold ran out
    for logs in (tmp_path / "a", tmp_path / "b"):
        bridge = log_counts((logs / "ros2_bridge.log").read_text())
        world = log_counts((logs / "world_sim.log").read_text())
        assert bridge["cmd_vel"] == len(script())
        assert bridge["cmd_vel_superseded"] == 0  # each twist commanded its frames
        # every frame waited for the bridge's setpoint, which world_sim obeyed
        assert world["setpoints"] == len(first) - 1
        assert world["forged"] == world["unsigned"] == world["lockstep_timeouts"] == 0


class Forger(OutsideSession):
    """An outside Zenoh session sending unsigned reverse setpoints for every tick with
    the bridge's own MAVLink ids."""

    def __init__(self, endpoint: str, keys: RunKeys) -> None:
        self.conf = zenoh_config(TransportOptions(listen=(), connect=(endpoint,)))
        self.keys = keys
        self.rounds = 0
        super().__init__()

    def _run(self) -> None:
        tx = MavlinkWriter(*BRIDGE)
        with zenoh.open(self.conf) as session:
            while not self.stop.wait(0.05):
                if not list(session.info.peers_zid()):
                    continue
                for tick in range(60):
                    session.put(self.keys.ugv_command, tx.velocity_setpoint(
                        VelocityCommand(tick, tick * DT, -2.0, 0.0)))
                self.rounds += 1


def test_a_signed_run_obeys_the_bridge_and_not_an_unsigned_forger_with_its_ids(
        domain: int, run_name: str, tmp_path: Path, free_port: int,
        show_logs: Callable[[Path], None], log_counts: Callable[[str], dict[str, int]]
        ) -> None:
    show_logs(tmp_path)
    with Controller(domain, script()) as controller, \
            Forger(f"tcp/127.0.0.1:{free_port}", RunKeys(run_name)) as forger:
        result = up(OPEN, run_name, status=None, log_dir=tmp_path, planner=False,
                    port=free_port,
                    ros2=["--domain", str(domain), "--command", "--wait-readers", "1"])
        assert controller.sent.is_set()

    assert forger.rounds > 0
    assert not (tmp_path / "mavlink.key").exists()  # the run's key, removed with it
    truths = result.collector.truths
    assert moved(truths) >= 1.0
    assert all(t.ugv.vx >= 0.0 for t in truths)  # never the forger's reverse
    world = log_counts((tmp_path / "world_sim.log").read_text())
    assert world["unsigned"] >= 60
    assert world["setpoints"] == len(truths) - 1  # the bridge's, one per frame


def test_a_secure_run_is_commanded_by_the_bridge_over_tls(
        domain: int, run_name: str, tmp_path: Path, show_logs: Callable[[Path], None],
        log_counts: Callable[[str], dict[str, int]]) -> None:
    show_logs(tmp_path)
    with Controller(domain, script()) as controller:
        result = up(OPEN, run_name, status=None, log_dir=tmp_path, planner=False,
                    new_certs=True,
                    ros2=["--domain", str(domain), "--command", "--wait-readers", "1"])
        assert controller.sent.is_set()

    assert result.outcome == "timeout"
    assert moved(result.collector.truths) >= 1.0
    assert not (tmp_path / "certs" / "ros2_bridge.key").exists()  # removed with the run
    assert (tmp_path / "certs" / "ros2_bridge.pem").is_file()
    assert result.exit_codes["ros2_bridge"] == 0
    bridge = log_counts((tmp_path / "ros2_bridge.log").read_text())
    assert bridge["setpoints"] == len(result.collector.truths)


KEYS = ("world/truth", "uav/tracks", "ugv/plan", "ugv/mavlink/telemetry",
        "ugv/mavlink/command")


@pytest.mark.parametrize("commander", ["ugv_planner", "ros2_bridge"])
def test_the_bridges_certificate_puts_only_the_command_key_and_only_as_commander(
        commander: str, run_name: str, tmp_path: Path, free_port: int) -> None:
    """A session with the recorder's certificate listens, enforcing the run's ACL on its
    ingress; one with the bridge's puts on the keys of every other process and on the
    command key. Only the command key arrives, and only when the bridge commands."""
    certs = tmp_path / "certs"
    make_certs(certs)
    endpoint = f"tls/127.0.0.1:{free_port}"
    keys = RunKeys(run_name)
    received: list[tuple[str, bytes]] = []
    listener = zenoh_config(TransportOptions(listen=(endpoint,), secure=str(certs),
                                             identity="recorder", commander=commander))
    bridge = zenoh_config(TransportOptions(listen=(), connect=(endpoint,), secure=str(certs),
                                           identity="ros2_bridge", commander=commander,
                                           connect_retry=True))
    linked = threading.Event()
    with zenoh.open(listener) as watch, zenoh.open(bridge) as insider:
        watch.declare_subscriber(keys.all, lambda s: received.append(
            (str(s.key_expr), s.payload.to_bytes())))
        watch.liveliness().declare_subscriber(
            keys.alive("ros2_bridge"), lambda s: linked.set(), history=True)
        insider.liveliness().declare_token(keys.alive("ros2_bridge"))
        assert linked.wait(20.0)  # it has a link, and its own token got through
        for _ in range(20):
            for chunk in KEYS:
                insider.put(f"{keys.prefix}/{chunk}", b"forged")
            linked.clear()
            linked.wait(0.02)
        # the owner's put of a key gets in (the control), after the forged ones
        plan = f"{keys.prefix}/ugv/plan"
        with zenoh.open(zenoh_config(TransportOptions(
                listen=(), connect=(endpoint,), secure=str(certs), identity="ugv_planner",
                commander=commander, connect_retry=True))) as planner:
            for _ in range(400):
                if (plan, b"genuine") in received:
                    break
                planner.put(plan, b"genuine")
                linked.wait(0.05)
        assert (plan, b"genuine") in received
        linked.wait(0.2)
    forged = {key for key, payload in received if payload == b"forged"}
    command = f"{keys.prefix}/ugv/mavlink/command"
    assert forged == ({command} if commander == "ros2_bridge" else set())
