"""Impostors on a run: a second world_sim is refused, an observer with another scenario too.

Processes join the test's Zenoh network (conftest); readiness is liveliness, the verdict
is each process's exit status and log.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import pytest

from protocol.scenario import load_scenario, with_overrides
from protocol.shell.process import fetch_scenario

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
EXIT_WITHIN = 30.0


def errors(log: str) -> list[str]:
    return [line for line in log.splitlines() if " ERROR " in line]


def test_a_second_world_sim_on_the_run_is_refused(cosim: Any) -> None:
    live = cosim.liveliness()
    first = cosim.world(cosim.scenario_file(PAPER))
    live.wait_alive(["world_sim"], [first])
    second = cosim.world(cosim.scenario_file(with_overrides(PAPER, {"seed": 7}), "other"),
                         name="world_sim_2")

    assert second.popen.wait(EXIT_WITHIN) == 2
    lines = errors(second.log())
    assert len(lines) == 1, second.log()
    assert "another world_sim" in lines[0]
    assert "already serves run" in lines[0]
    cosim.tap().wait_for(lambda _t: "a second world_sim" in first.log(),
                         "the first world_sim's warning", [first])
    first.check_running()


def test_an_observer_with_another_scenario_is_refused(cosim: Any) -> None:
    live = cosim.liveliness()
    world = cosim.world(cosim.scenario_file(PAPER))
    live.wait_alive(["world_sim"], [world])
    other = cosim.scenario_file(with_overrides(PAPER, {"obstacles.count": 2}), "other")
    observer = cosim.observer(other)

    assert observer.popen.wait(EXIT_WITHIN) == 2
    lines = errors(observer.log())
    assert len(lines) == 1, observer.log()
    assert "differs from the one world_sim" in lines[0]
    same = cosim.observer(cosim.scenario_file(PAPER, "same"), name="uav_observer_same")
    live.wait_alive(["uav_observer"], [same, world])  # the same scenario is welcome


def test_a_planner_with_its_own_file_and_another_seed_is_refused(cosim: Any) -> None:
    live = cosim.liveliness()
    world = cosim.world(cosim.scenario_file(PAPER))
    live.wait_alive(["world_sim"], [world])
    planner = cosim.start("ugv_planner", "ugv_planner.process",
                          ["--scenario", str(cosim.scenario_file(PAPER, "mine")),
                           "--seed", "99"])

    assert planner.popen.wait(EXIT_WITHIN) == 2
    lines = errors(planner.log())
    assert len(lines) == 1, planner.log()
    assert "differs from the one world_sim" in lines[0]


@pytest.mark.parametrize("flags", [["--seed", "99"], ["--mode", "realtime"],
                                   ["--set", "obstacles.count=8"]])
def test_a_process_that_fetches_the_scenario_refuses_overrides(cosim: Any,
                                                                flags: list[str]) -> None:
    """world_sim is the authority: a fetching process cannot disagree with it."""
    planner = cosim.start("ugv_planner", "ugv_planner.process", flags)

    assert planner.popen.wait(EXIT_WITHIN) == 2
    lines = errors(planner.log())
    assert len(lines) == 1, planner.log()
    assert f"{flags[0]} without --scenario" in lines[0]


def test_world_sim_serves_its_file_with_set_applied(cosim: Any) -> None:
    live = cosim.liveliness()
    world = cosim.start("world_sim", "world_sim.process",
                        ["--scenario", str(cosim.scenario_file(PAPER)), "--listen",
                         "tcp/127.0.0.1:0", "--set", "obstacles.count=8", "--seed", "6",
                         "--wait-for", "nobody_comes"])
    live.wait_alive(["world_sim"], [world])

    served = fetch_scenario(cosim.session, cosim.keys, threading.Event(), timeout=EXIT_WITHIN)
    assert (served.obstacles.count, served.seed) == (8, 6)
    assert served == with_overrides(PAPER, {"obstacles.count": 8, "seed": 6})
