"""Which Zenoh transport ``cosim up`` picks for a run, and that every process takes the flag."""

from __future__ import annotations

from pathlib import Path

from compose.launcher import LOWLATENCY_MAX_OBSTACLES, lowlatency_for
from protocol.scenario import load_scenario, with_overrides
from protocol.shell import transport_options
from world_sim.process import parse_args

PAPER = Path(__file__).resolve().parents[3] / "compose" / "scenarios" / "paper.toml"


def test_small_worlds_without_a_router_run_on_the_lowlatency_transport() -> None:
    base = load_scenario(PAPER)
    small = with_overrides(base, {"obstacles.count": LOWLATENCY_MAX_OBSTACLES})
    big = with_overrides(base, {"obstacles.count": LOWLATENCY_MAX_OBSTACLES + 1})
    assert lowlatency_for(small)
    assert not lowlatency_for(small, router=True)
    assert not lowlatency_for(big)


def test_the_lowlatency_flag_reaches_the_transport_options() -> None:
    assert transport_options(parse_args(["--zenoh-lowlatency"]), "world_sim").lowlatency
    assert not transport_options(parse_args([]), "world_sim").lowlatency
