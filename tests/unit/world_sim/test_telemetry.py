"""world_sim's Telemetry: what a frame puts, in which order, and the lockstep yield."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from protocol.keys import RunKeys
from protocol.scenario import load_scenario
from world_sim.shell.telemetry import Telemetry
from world_sim.world import World

ROOT = Path(__file__).resolve().parents[3]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")


class FakePublisher:
    def __init__(self, key: str, log: list[str]) -> None:
        self.key, self.log = key, log

    def put(self, payload: bytes, **_: Any) -> None:
        self.log.append(self.key.rsplit("/", 1)[-1])


class FakeSession:
    def __init__(self, log: list[str]) -> None:
        self.log = log

    def declare_publisher(self, key: str, **_: Any) -> FakePublisher:
        return FakePublisher(key, self.log)


@pytest.mark.parametrize("yields", [True, False])
def test_the_truth_goes_last_after_a_yield_when_asked(
        yields: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    log: list[str] = []
    monkeypatch.setattr(os, "sched_yield", lambda: log.append("yield"))
    telemetry = Telemetry(FakeSession(log), RunKeys("t"), PAPER,  # type: ignore[arg-type]
                          yield_before_truth=yields)
    truth = World(PAPER).truth
    telemetry.publish(truth, None, armed=True)
    # frame 0 also carries the heartbeats (on the same two keys)
    assert log == ["telemetry", "mavlink", "mavlink", "telemetry",
                   *(["yield"] if yields else []), "truth"]
