"""What the forged-command tests share (test_identities, test_security, test_signing).

Each attacks a live run of the paper scenario at seed 2 with setpoints reversing the
rover, and compares the run with its in-process twin; here are that scenario, its tick
length, the ticks forged every round, the frames, and the twin.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from compose.run.inprocess import EpisodeResult, run_episode
from protocol.mavlink import MavlinkWriter
from protocol.messages import VelocityCommand, WorldTruth
from protocol.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[2]
PAPER = with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                       {"seed": 2})
DT = PAPER.map.dt
FORGED_TICKS = range(0, 120)
"""Ticks the forged setpoints cover, every round (each frame is answered first)."""


def trajectory(truths: list[WorldTruth]) -> list[tuple[Any, ...]]:
    return [(t.tick, t.ugv.x, t.ugv.y, t.ugv.vx, t.ugv.vy, t.obstacles) for t in truths]


def reverse_setpoints(tx: MavlinkWriter, ticks: range = FORGED_TICKS) -> Iterator[bytes]:
    """``tx``'s setpoint frames reversing at 2 m/s, one per tick of ``ticks``."""
    for tick in ticks:
        yield tx.velocity_setpoint(VelocityCommand(tick, tick * DT, -2.0, 0.0))


def twin_episode() -> EpisodeResult:
    """PAPER run in-process, recorded: the trajectory an attacked run is compared with."""
    result = run_episode(PAPER, record=True)
    assert result.recording is not None
    return result
