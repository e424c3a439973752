"""The planner's lockstep step on a subscriber's thread (PlannerShell._direct), over fake
Zenoh declarations: a frame is answered as its tracks arrive, and a frame whose telemetry
came first does not wake the loop while the observer is alive."""

from __future__ import annotations

import logging
import threading
from contextlib import nullcontext
from pathlib import Path
from typing import Any

from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.mavlink import UGV_SYSTEM, MavlinkParser, MavlinkWriter
from protocol.messages import TrackList, VehicleState
from protocol.scenario import load_scenario, with_overrides
from protocol.shell.session import Received
from ugv_planner.process import PlannerShell

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                          {"timing.mode": "lockstep", "planner.name": "straight"})
KEYS = RunKeys("unit")


class FakePublisher:
    def __init__(self) -> None:
        self.puts: list[bytes] = []

    def put(self, payload: bytes, **_: Any) -> None:
        self.puts.append(payload)


class FakeSession:
    def __init__(self) -> None:
        self.publishers: dict[str, FakePublisher] = {}

    def declare_subscriber(self, *_: Any, **__: Any) -> nullcontext[None]:
        return nullcontext()

    def declare_publisher(self, key: str, **_: Any) -> FakePublisher:
        return self.publishers.setdefault(key, FakePublisher())


class FakeWatch:
    def __init__(self, alive: bool) -> None:
        self.alive = alive

    def is_alive(self, _key: str) -> bool:
        return self.alive


def planner(alive: bool) -> tuple[PlannerShell, FakeSession, FakeWatch]:
    session = FakeSession()
    shell = PlannerShell(session, SCENARIO, KEYS, threading.Event(),  # type: ignore[arg-type]
                         logging.getLogger("test"))
    shell.plan_pub = session.declare_publisher(KEYS.ugv_plan)  # type: ignore[assignment]
    watch = FakeWatch(alive)
    shell.link.inbox.direct = lambda: shell._direct(watch)  # type: ignore[arg-type]
    return shell, session, watch


def telemetry(tick: int) -> Received:
    tx = MavlinkWriter(UGV_SYSTEM, 1)
    state, t = VehicleState(1.0, 2.0), tick * SCENARIO.map.dt
    return Received(KEYS.ugv_telemetry, tx.local_position(state, t) + tx.attitude(state, t))


def tracks(tick: int) -> Received:
    t = tick * SCENARIO.map.dt
    payload = encode(TrackList(tick, t, 0, (), source_tick=tick))
    return Received(KEYS.uav_tracks, payload, source="observer-zid")


def setpoint_ticks(session: FakeSession) -> list[int]:
    parser = MavlinkParser()
    return [round(parser.parse(p)[0].time_boot_ms / (SCENARIO.map.dt * 1000))
            for p in session.publishers[KEYS.ugv_command].puts]


def test_telemetry_before_its_tracks_wakes_no_loop_and_the_tracks_answer_the_frame() -> None:
    shell, session, _ = planner(alive=True)
    shell.link.inbox.put(telemetry(0))
    assert not shell.link.inbox.wait(0.0)  # handled: nothing to do until the tracks
    assert setpoint_ticks(session) == []
    shell.link.inbox.put(tracks(0))
    assert setpoint_ticks(session) == [0]
    assert len(session.publishers[KEYS.ugv_plan].puts) == 1
    assert not shell.link.inbox.wait(0.0)


def test_without_the_observer_the_loop_is_woken_to_decide() -> None:
    shell, session, _ = planner(alive=False)
    shell.link.inbox.put(telemetry(0))
    assert shell.link.inbox.wait(0.0)  # the loop decides what no observer means
    assert setpoint_ticks(session) == []


def test_a_busy_loop_is_woken_instead() -> None:
    shell, session, _ = planner(alive=True)
    with shell._busy.lock:
        shell.link.inbox.put(telemetry(0))
        shell.link.inbox.put(tracks(0))
    assert setpoint_ticks(session) == []
    assert shell.link.inbox.wait(0.0)
