"""Standalone uav-observer and ugv-planner end with the world_sim they serve.

Started on their own (no launcher to stop them), they exit with the episode's outcome
once world_sim's final event arrives, and with 5 when world_sim vanishes without one.
"""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path
from typing import Any

import pytest

from protocol.errors import ExitCode
from protocol.scenario import load_scenario, with_overrides
from protocol.shell.world_end import VANISH_GRACE

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
PAPER = load_scenario(ROOT / "compose" / "scenarios" / "paper.toml")
EXIT_WITHIN = 30.0 + VANISH_GRACE
"""Deadline (s) for a process to exit: a failure guard on a loaded machine, not a limit."""


def _exit_code(node: Any) -> int:
    try:
        return int(node.popen.wait(EXIT_WITHIN))
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{node.name} still running {EXIT_WITHIN:.0f} s after "
                             f"world_sim ended; log:\n{node.log()}") from None


def test_observer_and_planner_exit_with_the_episode_outcome(cosim: Any) -> None:
    _tap, _live, nodes = cosim.mission(with_overrides(PAPER, {"seed": 1}))
    world = _exit_code(nodes["world_sim"])
    assert world in (ExitCode.SUCCESS, ExitCode.COLLISION, ExitCode.TIMEOUT), \
        nodes["world_sim"].log()

    assert _exit_code(nodes["uav_observer"]) == world
    assert _exit_code(nodes["ugv_planner"]) == world
    assert "world_sim's episode ended" in nodes["ugv_planner"].log()


def test_observer_and_planner_exit_5_when_world_sim_vanishes(cosim: Any) -> None:
    tap, _live, nodes = cosim.mission(with_overrides(PAPER, {"timing.mode": "realtime"}))
    tap.wait_for(lambda t: t.last_tick() >= 5, "5 frames", list(nodes.values()))
    nodes["world_sim"].signal(signal.SIGKILL)  # no final event, no goodbye

    assert _exit_code(nodes["uav_observer"]) == ExitCode.PEER_UNAVAILABLE
    assert _exit_code(nodes["ugv_planner"]) == ExitCode.PEER_UNAVAILABLE
    assert "world_sim left without a final event" in nodes["uav_observer"].log()
